# expect: exit 2 faults[0].t_end: expected a time after t_start
faults:
  - {kind: tag_occlusion, t_start: 2.0, t_end: 1.0}
