# expect: exit 2 scenario.duration_s: expected a number
duration_s: long
