# expect: exit 2 scenario.faults[0].t_start: expected a finite number, got inf
faults:
  - {kind: tag_occlusion, t_start: .inf}
