# expect: exit 2 faults[0].rate: expected a probability 0 to 1
faults:
  - {kind: camera_frame_drop, rate: 1.5}
