# expect: exit 2 scenario.duration_s: expected a number, got 'ten'
duration_s: 'ten'
