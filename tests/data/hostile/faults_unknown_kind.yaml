# expect: exit 2 faults[0].kind: expected one of
faults:
  - {kind: meteor_strike, t_start: 1.0}
