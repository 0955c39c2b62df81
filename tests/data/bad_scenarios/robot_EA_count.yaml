# expect: exit 2 robot.cable_EA_N: expected 1 or 8 numbers, got 3
robot: robots/EA_count.yaml
