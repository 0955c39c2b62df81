# expect: exit 2 scenario.faults[0].cable: expected one of ['a whole number', 'null'], got 1.5
faults:
  - {kind: cable_break, cable: 1.5, t_start: 1.0}
