# expect: exit 2 scenario.faults[0].cable: expected one of ['a whole number', 'null'], got True
faults:
  - {kind: cable_break, cable: true, t_start: 1.0}
