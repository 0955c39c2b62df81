# expect: exit 0
experiment: drops
duration_s: 0.2
settle_s: 0.2
faults:
  - {kind: camera_frame_drop, rate: 1.0, t_start: 0.0}
