# expect: exit 2 scenario.initial_pose.xyz[0]: expected a finite number
initial_pose:
  xyz: [.nan, 0.1, 0.3]
  rxyz_deg: [0, 0, 0]
