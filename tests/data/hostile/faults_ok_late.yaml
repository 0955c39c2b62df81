# expect: exit 0
experiment: late_faults
duration_s: 0.2
settle_s: 0.2
faults:
  - {kind: cable_break, cable: 3, t_start: 100.0}
  - {kind: sensor_stuck, cable: 2, t_start: 0.1, value: 10.0}
