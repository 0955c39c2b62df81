# expect: exit 0
experiment: bounds
duration_s: 0.05
settle_s: 0.0
log_rate_hz: 10000.0
