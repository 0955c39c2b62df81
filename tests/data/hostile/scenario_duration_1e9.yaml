# expect: exit 2 duration_s: expected at most 1e+06 s
duration_s: 1e9
