# expect: exit 2 latency_s: expected less than the control period and twice the tension loop
latency_s: 0.05
