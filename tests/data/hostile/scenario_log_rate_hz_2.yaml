# expect: exit 2 scenario.log_rate_hz: expected one of ['a number', 'null'], got inf
log_rate_hz: .inf
