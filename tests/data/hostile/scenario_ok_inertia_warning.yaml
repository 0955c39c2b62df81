# expect: exit 0 warning: robot.inertia_P_about_com
experiment: placeholder
robot: robot_ok_placeholder_inertia.yaml
duration_s: 0.2
settle_s: 0.2
