# A NIST RoboCrane-type robot: six cables from three exit points (two cables
# a point) to three anchor points of a triangular platform (two cables a
# point), an inverted octahedron. Six cables, so the wrench matrix is square.
name: robocrane
exit_points_W:
  - [0.0, 1.2, 2.5]        # A1 = A2
  - [0.0, 1.2, 2.5]
  - [-1.03923, -0.6, 2.5]  # A3 = A4
  - [-1.03923, -0.6, 2.5]
  - [1.03923, -0.6, 2.5]   # A5 = A6
  - [1.03923, -0.6, 2.5]
anchor_points_P:
  - [0.216506, 0.125, 0.05]   # B1 = B6
  - [-0.216506, 0.125, 0.05]  # B2 = B3
  - [-0.216506, 0.125, 0.05]
  - [0.0, -0.25, 0.05]        # B4 = B5
  - [0.0, -0.25, 0.05]
  - [0.216506, 0.125, 0.05]
mass_kg: 5.0
com_P: [0.0, 0.0, 0.0]
# A uniform 0.5 x 0.5 x 0.1 m slab.
inertia_P_about_com:
  - [0.108333, 0.0, 0.0]
  - [0.0, 0.108333, 0.0]
  - [0.0, 0.0, 0.208333]
cable_EA_N: [20000.0]
cable_damping_Ns_per_m: [40.0]
max_tension_N: 200.0
platform_size_m: [0.5, 0.5, 0.1]
initial_pose:
  xyz: [0.0, 0.0, 1.2]
  rxyz_deg: [0.0, 0.0, 0.0]
tension_sensor:
  min_N: -25.0
  max_N: 200.0
  accuracy_N: 0.24
  repeatability_N: 0.01
