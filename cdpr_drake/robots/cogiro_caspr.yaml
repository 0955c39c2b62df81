# CoGiRo (LIRMM and Tecnalia; Gouttefarde, Collard, Riehl and Baradat, IEEE
# T-RO 2015): a suspended CDPR of 8 cables in a 15 x 11 x 6 m frame. Its
# geometry, mass, centre of mass, inertia, initial pose and cable force range
# (force_min 100 N, force_max 5000 N) are those of the CoGiRo model in
# CASPR's model library (BSD-3-Clause), read by `cdpr-drake import-caspr`;
# the cables' stiffness and damping, the winches and the sensors, which
# CASPR's model does not give, are those of robots/cogiro.yaml (sourced
# there). robots/cogiro.yaml is a different robot: ACROBOT's layout scaled
# to CoGiRo's frame. World W: CASPR's frame 0, +z up, the floor at z = 0.
# Platform P: CASPR's joint frame (its anchors lie on two levels, z = 0 and
# z = 1 m: the cables cross, as on the built robot).
name: cogiro_caspr
exit_points_W:
- [-7.1775, -5.4361, 5.3911]
- [-7.4594, -5.1504, 5.3999]
- [-7.3911, 5.194, 5.3976]
- [-7.1026, 5.4753, 5.4094]
- [7.2398, 5.3759, 5.4093]
- [7.5208, 5.0851, 5.42]
- [7.4461, -5.2539, 5.3874]
- [7.1608, -5.5342, 5.3973]
anchor_points_P:
- [0.5032, -0.4928, 0.0]
- [-0.5097, 0.3508, 0.9976]
- [-0.5032, -0.27, 0.0]
- [0.496, 0.3561, 0.9996]
- [-0.5032, 0.4928, 0.0]
- [0.4998, -0.3404, 0.9991]
- [0.5021, 0.275, -0.0007]
- [-0.5045, -0.3463, 0.9976]
mass_kg: 91.058
com_P: [-0.034, -0.013, 0.264]
inertia_P_about_com:
- [36.598, -0.453, 3.012]
- [-0.453, 35.982, -1.539]
- [3.012, -1.539, 25.439]
# Cables: Dyneema SK78 12-strand braid, 8 mm, as robots/cogiro.yaml, whose
# notes give the effective EA (rope in series with drum, pulleys and frame)
# and the damping (about 8 % of critical for the cable modes).
cable_EA_N: [600000.0]
cable_damping_Ns_per_m: [400.0]
max_tension_N: 5000.0
platform_size_m: [1.01, 0.986, 1.0]
winch:
  # Industrial servo winches of a robot this size (robots/cogiro.yaml).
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
  location: anchor
initial_pose:
  xyz: [0.0, 0.0, 2.0]
  rxyz_deg: [0.0, 0.0, 0.0]
