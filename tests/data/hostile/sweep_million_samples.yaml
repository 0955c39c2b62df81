# expect: exit 2 sweep: 1000000 samples
monte_carlo: {samples: 1000000}
