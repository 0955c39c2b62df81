# expect: exit 2 grid[0].values[0]: control_rate_hz: expected at most 1000 Hz
grid: [{key: control_rate_hz, values: [1000000.0]}]
