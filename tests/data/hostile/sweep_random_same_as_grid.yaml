# expect: exit 2 monte_carlo.parameters[0].key: 'tca.k_c' is also a grid axis
grid: [{key: tca.k_c, values: [0.02]}]
monte_carlo:
  parameters: [{key: tca.k_c, distribution: 0.03}]
