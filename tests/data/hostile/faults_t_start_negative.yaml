# expect: exit 2 faults[0].t_start: expected a time ≥ 0 s
faults:
  - {kind: tag_occlusion, t_start: -1.0}
