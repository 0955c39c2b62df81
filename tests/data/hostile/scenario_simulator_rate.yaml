# expect: exit 2 simulator.target_realtime_rate: expected a number ≥ 0
simulator: {target_realtime_rate: -1.0}
