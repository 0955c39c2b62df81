# expect: exit 2 faults[0].seed: expected a whole number ≥ 0, got -1
faults:
  - {kind: camera_frame_drop, rate: 0.5, seed: -1}
