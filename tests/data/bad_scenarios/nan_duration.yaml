# expect: exit 2 scenario.duration_s: expected a finite number
duration_s: .nan
