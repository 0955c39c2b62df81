# expect: exit 0
experiment: short
duration_s: 0.2
settle_s: 0.2
