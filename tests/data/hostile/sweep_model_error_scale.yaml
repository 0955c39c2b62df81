# expect: exit 2 grid[0].values[0]: expected a number ≥ 0, got -1
grid: [{key: model_error_scale, values: [-1]}]
