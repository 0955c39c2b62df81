# expect: exit 2 tca.tau_threshold_N: expected below the cables' maximum tension (75 N
tca:
  tau_threshold_N: 75.0
