# expect: robot.max_tension_N: expected a positive finite number
robot: robots/max_tension_zero.yaml
