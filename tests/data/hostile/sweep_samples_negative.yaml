# expect: exit 2 monte_carlo.samples: expected a whole number ≥ 1, got -5
monte_carlo: {samples: -5}
