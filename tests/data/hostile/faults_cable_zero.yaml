# expect: exit 2 faults[0].cable: expected a cable number 1 to 8, got 0
faults:
  - {kind: cable_break, cable: 0, t_start: 1.0}
