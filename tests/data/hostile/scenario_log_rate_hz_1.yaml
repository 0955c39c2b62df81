# expect: exit 2 log_rate_hz: expected a positive number
log_rate_hz: -1.0
