# expect: exit 2 grid[0].values[0]: experiment: expected a name, not a path
grid: [{key: experiment, values: ['../x']}]
