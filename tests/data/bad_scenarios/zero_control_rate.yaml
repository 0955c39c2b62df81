# expect: exit 2 control_rate_hz: expected a positive number
control_rate_hz: 0
