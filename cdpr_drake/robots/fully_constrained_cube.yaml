# A fully-constrained 8-cable CDPR in a 1.2 m cube (the ACROBOT frame's size):
# four cables from the top corners, four from the bottom corners of the same
# cube, so the cables pull the platform from above and below and tensions can
# be raised antagonistically (m = n + 2 = 8 for 6 DoF).
#
# World W: origin at the centre of the cube's floor, +z up. Exit points at
# the cube's corners: C1-C4 at the top (z = 1.2 m), C5-C8 at the bottom
# (z = 0), both sets in the order (-,-), (+,-), (+,+), (-,+) in (x, y).
#
# Platform P: a 0.2 x 0.2 x 0.1 m box, origin at its centre. The top cables
# end on the top face, the bottom cables on the bottom face, each on a corner
# that is not the one facing its exit point, so the cables cross: chosen among
# all 8! assignments of exit points to platform corners as the one whose
# smallest feasible tension (max-min LP, tensions up to 100 N) is largest
# over four poses spread in the cube with up to 20 deg of rotation (19.6 N;
# straight, non-crossing cables cannot resist a torque about z at all). With
# it the static feasible workspace at the identity orientation, tensions in
# [5, 200] N, is 0.70 m^3, 41 % of the cube, around its centre (0.57 m^3 at
# 10 N; cdpr-drake workspace --robot fully_constrained_cube).
name: fully_constrained_cube
exit_points_W:
  - [-0.6, -0.6, 1.2]   # A1 top
  - [0.6, -0.6, 1.2]    # A2 top
  - [0.6, 0.6, 1.2]     # A3 top
  - [-0.6, 0.6, 1.2]    # A4 top
  - [-0.6, -0.6, 0.0]   # A5 bottom
  - [0.6, -0.6, 0.0]    # A6 bottom
  - [0.6, 0.6, 0.0]     # A7 bottom
  - [-0.6, 0.6, 0.0]    # A8 bottom
anchor_points_P:
  - [0.1, -0.1, 0.05]   # B1 top face
  - [-0.1, 0.1, 0.05]   # B2
  - [-0.1, -0.1, 0.05]  # B3
  - [0.1, 0.1, 0.05]    # B4
  - [0.1, 0.1, -0.05]   # B5 bottom face
  - [-0.1, -0.1, -0.05] # B6
  - [-0.1, 0.1, -0.05]  # B7
  - [0.1, -0.1, -0.05]  # B8
# A 2 kg aluminium box with the camera; uniform 0.2 x 0.2 x 0.1 m box inertia.
mass_kg: 2.0
com_P: [0.0, 0.0, 0.0]
inertia_P_about_com:
  - [0.008333, 0.0, 0.0]
  - [0.0, 0.008333, 0.0]
  - [0.0, 0.0, 0.013333]
# The same Dyneema SK78 2 mm cable paths as ACROBOT, hence the same effective
# EA (rope in series with drums, pulleys, sensors and frame; see acrobot.yaml):
# it sets the cable mode near 100-150 rad/s at this mass.
cable_EA_N: [5000.0]
cable_damping_Ns_per_m: [20.0]
# A fully-constrained robot carries antagonistic pretension on top of the
# weight, so its sensors and winches are rated higher than ACROBOT's 75 N:
# 20 kg-class load cells, and 200 N well under the rope's ~3 kN break load.
max_tension_N: 200.0
platform_size_m: [0.2, 0.2, 0.1]
# Where plant-demo starts, and a scenario on this robot that sets no
# initial_pose of its own (scenarios/cube_E4.yaml's start).
initial_pose:
  xyz: [0.2, 0.12, 0.55]
  rxyz_deg: [-10.0, 8.0, 4.0]
winch:
  max_velocity_m_per_s: 0.5
  max_acceleration_m_per_s2: 5.0
  time_constant_s: 0.1
tension_sensor:
  min_N: -50.0
  max_N: 250.0
  accuracy_N: 0.5
  repeatability_N: 0.02
