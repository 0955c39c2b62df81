# expect: exit 2 initial_pose: the cables cannot hold the platform
initial_pose: {xyz: [0.0, 0.0, 1.5], rxyz_deg: [0, 0, 0]}
