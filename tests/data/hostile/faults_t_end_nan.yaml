# expect: exit 2 scenario.faults[0].t_end: expected one of ['a number', 'null'], got nan
faults:
  - {kind: tag_occlusion, t_start: 1.0, t_end: .nan}
