# expect: exit 2 grid[0].values[1]: tca.k_c: expected a number ≥ 0
grid: [{key: tca.k_c, values: [0.02, -1.0]}]
