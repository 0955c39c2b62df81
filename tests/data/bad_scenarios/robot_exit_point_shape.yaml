# expect: exit 2 robot.exit_points_W
robot: robots/exit_point_shape.yaml
