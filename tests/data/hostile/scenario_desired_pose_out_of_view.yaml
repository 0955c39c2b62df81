# expect: exit 2 desired_pose: the tag is outside
desired_pose: {xyz: [0.5, 0.5, 0.3], rxyz_deg: [0, 0, 0]}
