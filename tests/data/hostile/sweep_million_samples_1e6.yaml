# expect: exit 2 monte_carlo.samples
monte_carlo: {samples: 1e6}
