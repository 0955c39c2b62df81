# expect: exit 2 log_rate_hz: expected at most 10000 Hz
log_rate_hz: 1e9
