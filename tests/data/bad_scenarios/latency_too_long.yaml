# expect: latency_s: expected less than the control and TCA periods
latency_s: 0.05
