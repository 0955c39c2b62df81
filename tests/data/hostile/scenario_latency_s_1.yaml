# expect: exit 2 latency_s: expected a number ≥ 0, got -0.001
latency_s: -0.001
