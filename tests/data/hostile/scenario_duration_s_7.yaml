# expect: exit 2 scenario.duration_s: expected a number, got {'a': 1}
duration_s: {a: 1}
