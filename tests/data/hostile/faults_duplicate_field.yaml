# expect: exit 2 scenario.faults[0].cable: duplicate key
faults:
  - {kind: cable_break, cable: 1, cable: 2, t_start: 1.0}
