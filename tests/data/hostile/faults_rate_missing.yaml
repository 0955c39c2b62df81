# expect: exit 2 faults[0].rate: required by kind 'camera_frame_drop'
faults:
  - {kind: camera_frame_drop}
