# expect: exit 2 (not UTF-8 text)
experiment: café
