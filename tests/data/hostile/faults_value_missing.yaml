# expect: exit 2 faults[1].value: required by kind 'sensor_stuck'
faults:
  - {kind: tag_occlusion, t_start: 1.0, t_end: 1.5}
  - {kind: sensor_stuck, cable: 2, t_start: 1.0}
