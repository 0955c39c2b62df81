# expect: exit 2 robot: cannot read file
robot: missing_robot.yaml
