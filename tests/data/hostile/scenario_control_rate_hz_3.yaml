# expect: exit 2 scenario.control_rate_hz: expected a finite number, got nan
control_rate_hz: .nan
