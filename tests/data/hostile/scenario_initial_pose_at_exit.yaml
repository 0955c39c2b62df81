# expect: exit 2 robot.cable_EA_N: the platform's fastest cable mode at the scenario's initial_pose
initial_pose: {xyz: [-0.5499, -0.4425, 1.1305999], rxyz_deg: [0, 0, 0]}
