# expect: exit 2 robot.cable_EA_N: expected positive values
robot: robots/negative_EA.yaml
