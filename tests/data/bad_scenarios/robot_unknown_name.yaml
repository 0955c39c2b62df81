# expect: exit 2 robot: expected a YAML file or one of
robot: rockbot
