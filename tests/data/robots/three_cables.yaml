# A suspended platform on three cables (exit points on a circle of radius 1 m,
# anchors on one of 0.1 m): under-constrained, it hangs where its lengths say.
name: three_cables
exit_points_W:
  - [0.0, 1.0, 2.0]
  - [-0.866025, -0.5, 2.0]
  - [0.866025, -0.5, 2.0]
anchor_points_P:
  - [0.0, 0.1, 0.05]
  - [-0.0866025, -0.05, 0.05]
  - [0.0866025, -0.05, 0.05]
mass_kg: 3.0
com_P: [0.0, 0.0, -0.01]
inertia_P_about_com:
  - [0.0125, 0.0, 0.0]
  - [0.0, 0.0125, 0.0]
  - [0.0, 0.0, 0.02]
cable_EA_N: [5000.0]
cable_damping_Ns_per_m: [20.0]
max_tension_N: 100.0
platform_size_m: [0.2, 0.2, 0.1]
initial_pose:
  xyz: [0.05, 0.0, 1.0]
  rxyz_deg: [0.0, 0.0, 0.0]
tension_sensor:
  max_N: 100.0
