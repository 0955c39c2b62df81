# expect: exit 2 sweep.monte_carlo.parameters[0].distribution: tag !Poisson is not allowed
monte_carlo:
  parameters: [{key: tca.k_c, distribution: !Poisson {lam: 1}}]
