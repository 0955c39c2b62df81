# expect: exit 2 latency_s: expected less than the control period
latency_s: 1.0
