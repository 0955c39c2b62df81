# expect: exit 2 overrides: settle_s: expected at most 60 s
overrides: [settle_s=1.0e+9]
