# expect: exit 2 robot.cable_damping_Ns_per_m: the platform's fastest cable mode
robot: robot_damping_huge.yaml
