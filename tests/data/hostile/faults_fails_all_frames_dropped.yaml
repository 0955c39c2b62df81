# expect: exit 1 target
experiment: dropped
duration_s: 0.2
settle_s: 0.2
end: {target_lost_timeout_s: 0.1}
faults:
  - {kind: camera_frame_drop, rate: 1.0, t_start: 0.0}
