# expect: exit 2 scenario.duration_s: duplicate key
duration_s: 1.0
duration_s: 2.0
