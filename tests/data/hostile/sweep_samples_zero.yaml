# expect: exit 2 monte_carlo.samples: expected a whole number ≥ 1
monte_carlo: {samples: 0}
