# expect: exit 2 tca.tau_threshold_N: expected below the cables' maximum tension
tca:
  tau_threshold_N: 100.0
