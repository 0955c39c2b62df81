# expect: exit 0
experiment: aliases
duration_s: 0.2
settle_s: 0.2
faults:
  - &f {kind: tag_occlusion, t_start: 0.1, t_end: 0.15}
  - *f
