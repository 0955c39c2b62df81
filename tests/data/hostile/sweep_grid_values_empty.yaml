# expect: exit 2 grid[0].values: expected at least one value
grid: [{key: tca.k_c, values: []}]
