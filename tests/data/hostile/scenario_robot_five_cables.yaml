# expect: exit 2 robot: visual servoing of the platform's 6 degrees of freedom needs at least 6 cables
robot: robot_five_cables.yaml
