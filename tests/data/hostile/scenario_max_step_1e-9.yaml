# expect: exit 2 simulator.max_step_size: expected at least 0.0001 s
simulator: {max_step_size: 1e-9}
