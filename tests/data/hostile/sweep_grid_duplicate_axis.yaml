# expect: exit 2 grid[1].key: 'tca.k_c' is already an axis
grid: [{key: tca.k_c, values: [0.02]}, {key: tca.k_c, values: [0.04]}]
