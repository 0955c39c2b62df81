# expect: robot.mass_lb: unknown key
robot: robots/unknown_key.yaml
