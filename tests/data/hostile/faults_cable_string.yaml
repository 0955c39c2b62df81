# expect: exit 2 scenario.faults[0].cable: expected one of ['a whole number', 'null'], got 'one'
faults:
  - {kind: cable_break, cable: one, t_start: 1.0}
