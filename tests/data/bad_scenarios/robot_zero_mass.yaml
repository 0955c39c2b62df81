# expect: robot.mass_kg: expected a positive number
robot: robots/zero_mass.yaml
