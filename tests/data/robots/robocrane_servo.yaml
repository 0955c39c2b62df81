# 2.5D visual servoing of the RoboCrane-type robot (robocrane.yaml, taken
# from this file's folder): six cables, so A is square. Camera 6 cm under
# the platform's centre looking down, a 20 cm tag on the floor under the
# middle of the path; the goal comes from desired_pose.
experiment: robocrane_servo
description: "RoboCrane-type robot, six cables: 2.5D VS + TCA, no slack"
robot: robocrane.yaml
duration_s: 8.0
initial_pose:
  xyz: [0.0, 0.0, 1.2]
  rxyz_deg: [0.0, 0.0, 0.0]
desired_pose:
  xyz: [0.1, -0.08, 1.35]
  rxyz_deg: [3.0, -2.0, 8.0]
camera:
  X_PC:
    xyz: [0.0, 0.0, -0.06]
    rxyz_deg: [180.0, 0.0, 0.0]
  X_WT:
    xyz: [0.05, -0.04, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  tag_size_m: 0.2
slack_m: 0.0
tca:
  enabled: true
