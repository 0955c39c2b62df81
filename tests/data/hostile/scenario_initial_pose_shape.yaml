# expect: exit 2 initial_pose: expected xyz and rxyz_deg of 3 numbers
initial_pose: {xyz: [0.1, 0.2], rxyz_deg: [0, 0, 0]}
