# E4 on the fully-constrained cube (robots/fully_constrained_cube.yaml):
# 2.5D VS + TCA, 4 cm slack added on the top cables C1 and C2.
#
# Poses: ACROBOT-like moves, 20 cm higher (the cube holds the platform from
# below too), inside the cube's static feasible workspace all the way: the
# straight path stays feasible up to tau_lb = 55 N with tensions <= 200 N
# (cdpr_drake.workspace.largest_feasible_tau_lb).
# Camera: 8 cm under the platform centre (3 cm, -2 cm off it), optical axis
# down (+Cz = -Pz). Tag: a 12 cm AprilTag on the floor, face up, under the
# middle of the camera's path. The servo's goal X_CdT = (X_WP* X_PC)^-1 X_WT
# comes from desired_pose (Scenario.validate), so the servo ends there; along
# the straight path the tag's corners stay >= 150 px inside the image, the tag
# 89-94 px wide.
#
# What this run shows: the static pretension of a fully-constrained robot
# (kinematics.static_tensions maximises the smallest tension, which drives
# one cable to the 200 N limit) stretches the cables by 2-4 cm (tau l / EA):
# the platform takes up the 4 cm of slack by moving a little, C1/C2 stay
# taut (above 80 N) and TCA does not act. From about 6.5 cm of slack
# the crossed platform loses its pretension and unwinds by ~150 deg about z
# while settling; see the README's tension-management section.
experiment: cube_E4
description: "fully-constrained cube: 2.5D VS + TCA, 4 cm slack on C1 and C2"
robot: fully_constrained_cube
duration_s: 10.0
initial_pose:
  xyz: [0.2, 0.12, 0.55]
  rxyz_deg: [-10.0, 8.0, 4.0]
desired_pose:
  xyz: [-0.12, -0.18, 0.7]
  rxyz_deg: [8.0, -10.0, 20.0]
camera:
  X_PC:
    xyz: [0.03, -0.02, -0.08]
    rxyz_deg: [180.0, 0.0, 0.0]
  X_WT:
    xyz: [0.08, -0.05, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  tag_size_m: 0.12
slack_cables: [1, 2]
slack_m: 0.04
pretension_min_N: 10.0
tca:
  enabled: true
  rate_hz: 25.0
  # The path stays feasible up to 55 N; 10 N keeps the SFW large (0.57 m^3,
  # against 0.70 m^3 at 5 N) and is 20 sensor accuracies.
  tau_threshold_N: 10.0
  # k_c tau_t = 0.04 m/s on a fully slack cable, as ACROBOT's 0.04 x 1 N.
  k_c: 0.004
