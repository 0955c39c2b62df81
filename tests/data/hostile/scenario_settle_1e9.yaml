# expect: exit 2 settle_s: expected at most 60 s
settle_s: 1e9
