# expect: exit 2 settle_s: expected a number ≥ 0
settle_s: -1.0
