# expect: robot.mass_kg: expected a positive finite number
robot: robots/zero_mass.yaml
