# expect: exit 0
experiment: bom
duration_s: 0.2
settle_s: 0.2
