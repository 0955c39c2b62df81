# expect: robot: expected a YAML file or one of
robot: rockbot
