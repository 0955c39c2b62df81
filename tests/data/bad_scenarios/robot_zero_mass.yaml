# expect: exit 2 robot.mass_kg: expected a positive number
robot: robots/zero_mass.yaml
