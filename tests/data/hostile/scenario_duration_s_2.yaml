# expect: exit 2 duration_s: expected a positive number
duration_s: 0.0
