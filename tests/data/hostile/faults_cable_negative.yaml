# expect: exit 2 faults[0].cable: expected a cable number 1 to 8
faults:
  - {kind: cable_break, cable: -1, t_start: 1.0}
