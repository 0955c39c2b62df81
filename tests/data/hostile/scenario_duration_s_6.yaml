# expect: exit 2 scenario.duration_s: expected a number, got [1.0, 2.0]
duration_s: [1.0, 2.0]
