# expect: exit 2 scenario.faults[0].value: expected one of ['a number', 'null'], got nan
faults:
  - {kind: sensor_stuck, cable: 2, t_start: 1.0, value: .nan}
