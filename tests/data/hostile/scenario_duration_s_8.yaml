# expect: exit 2 scenario.duration_s: expected a number, got True
duration_s: true
