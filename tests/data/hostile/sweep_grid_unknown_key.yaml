# expect: exit 2 grid[0].values[0]: scenario.nope: unknown key
grid: [{key: nope, values: [1]}]
