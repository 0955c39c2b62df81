# expect: exit 2 tca.k_c: expected a number ≥ 0
tca:
  k_c: -0.04
