# expect: exit 2 faults[0].t_end: not used by kind 'cable_break'
faults:
  - {kind: cable_break, cable: 1, t_start: 1.0, t_end: 2.0}
