# expect: exit 2 robot.mass_kg: expected a positive number
robot: robot_mass_zero.yaml
