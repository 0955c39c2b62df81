# expect: exit 2 robot.mass_lb: unknown key
robot: robots/unknown_key.yaml
