# expect: exit 2 control_rate_hz: expected at most 1000 Hz
control_rate_hz: 1e6
latency_s: 0.0
