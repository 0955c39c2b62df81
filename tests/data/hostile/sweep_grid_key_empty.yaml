# expect: exit 2 grid[0].key: expected a dotted scenario key
grid: [{key: '', values: [1]}]
