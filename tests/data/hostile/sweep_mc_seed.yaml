# expect: exit 2 monte_carlo.seed: expected 0 to 2**32 - 1
monte_carlo: {seed: -1}
