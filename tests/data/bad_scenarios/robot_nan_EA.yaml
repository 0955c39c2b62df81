# expect: exit 2 robot.cable_EA_N[0]: expected a finite number
robot: robots/nan_EA.yaml
