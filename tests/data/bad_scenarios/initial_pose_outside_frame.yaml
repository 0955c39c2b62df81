# expect: exit 2 initial_pose: the cables cannot hold the platform
initial_pose:
  xyz: [0.9, 0.0, 0.3]
  rxyz_deg: [0.0, 0.0, 0.0]
