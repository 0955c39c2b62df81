# expect: exit 1 target
experiment: occluded
duration_s: 0.2
settle_s: 0.2
end: {target_lost_timeout_s: 0.1}
faults:
  - {kind: tag_occlusion, t_start: 0.02}
