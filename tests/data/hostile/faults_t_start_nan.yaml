# expect: exit 2 scenario.faults[0].t_start: expected a finite number, got nan
faults:
  - {kind: tag_occlusion, t_start: .nan}
