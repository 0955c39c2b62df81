# expect: exit 2 robot.max_tension_N: expected a positive number
robot: robots/max_tension_zero.yaml
