# A CoGiRo-class large suspended CDPR (LIRMM / Tecnalia, 15 x 11 x 6 m frame,
# 8 cables; Gouttefarde et al., IEEE T-RO 2015). Not CoGiRo's measured
# geometry: ACROBOT's crossed suspended layout (the same design family)
# scaled to a 15 x 11 m footprint with exit points 5.5 m above the floor,
# and a 1.0 x 0.95 x 0.8 m platform.
#
# World W: origin at the centre of the floor, +z up. Platform P: origin at
# the centre of the platform box.
name: cogiro
exit_points_W:
  - [-6.782, -5.5, 5.5]    # A1
  - [-7.5, -4.874, 5.5]    # A2
  - [-7.5, 4.927, 5.5]     # A3
  - [-6.782, 5.5, 5.5]     # A4
  - [6.711, 5.5, 5.5]      # A5
  - [7.428, 4.927, 5.5]    # A6
  - [7.5, -4.927, 5.5]     # A7
  - [6.711, -5.448, 5.5]   # A8
anchor_points_P:
  - [0.43, -0.475, 0.393]   # B1
  - [-0.5, 0.402, -0.387]   # B2
  - [-0.5, -0.408, 0.393]   # B3
  - [0.418, 0.475, -0.4]    # B4
  - [-0.461, 0.475, 0.4]    # B5
  - [0.5, -0.408, -0.393]   # B6
  - [0.497, 0.416, 0.393]   # B7
  - [-0.415, -0.475, -0.393] # B8
# A 100 kg welded-aluminium platform with its tooling; inertia of a uniform
# 1.0 x 0.95 x 0.8 m box of that mass about its centre.
mass_kg: 100.0
com_P: [0.0, 0.0, 0.0]
inertia_P_about_com:
  - [12.85, 0.0, 0.0]
  - [0.0, 13.67, 0.0]
  - [0.0, 0.0, 15.85]
# Effective axial stiffness, N. Cables: Dyneema SK78 12-strand braid,
# 8 mm, about 40 kN breaking load at 3.5 % elongation, so the rope alone has a
# secant EA of about 40e3 / 0.035 = 1.1e6 N (a 7x19 steel rope of the same
# size, 25 mm^2 of metal at E = 100 GPa, would be 2.5e6 N). The platform
# feels the rope in series with drum, pulleys and a 6 m-high frame whose
# top deflects under cable load (about 2e5 N/m per exit point): for a 12 m
# cable, k = 1 / (12 / 1.1e6 + 1 / 2e5) = 6.3e4 N/m, i.e. EA_eff = k l =
# 7.5e5 N, nearer 6e5 N on the longest (17 m) cables. We take 6e5 N. At
# ~300 N per cable that is a few millimetres of stretch, and the cable modes
# of the 100 kg platform sit near 50-80 rad/s.
cable_EA_N: [600000.0]
# About 8 % of critical damping of the cable modes (ACROBOT's ratio).
cable_damping_Ns_per_m: [400.0]
# Winch and pulley rating: a tenth of the rope's breaking load.
max_tension_N: 4000.0
platform_size_m: [1.0, 0.95, 0.8]
# Where plant-demo starts, and a scenario on this robot that sets no
# initial_pose of its own (scenarios/cogiro_E4.yaml's start).
initial_pose:
  xyz: [1.0, 0.6, 1.8]
  rxyz_deg: [-8.0, 5.0, 4.0]
winch:
  # Industrial servo winches of a robot this size.
  max_velocity_m_per_s: 2.0
  max_acceleration_m_per_s2: 5.0
  time_constant_s: 0.05
tension_sensor:
  # 5 kN load cells at the exit pulleys: 0.05 % FS accuracy, 0.02 % FS
  # repeatability; range slightly beyond the winches' rating.
  min_N: -500.0
  max_N: 5000.0
  accuracy_N: 2.5
  repeatability_N: 1.0
