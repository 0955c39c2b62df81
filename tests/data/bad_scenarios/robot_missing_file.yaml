# expect: exit 2 robot: cannot read file robots/no_such_robot.yaml
robot: robots/no_such_robot.yaml
