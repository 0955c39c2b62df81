# A four-cable cable cam: every cable from a corner of the frame to one
# anchor point on top of the camera body (a shared anchor point).
name: cable_cam
exit_points_W:
  - [-1.0, -0.8, 2.0]
  - [1.0, -0.8, 2.0]
  - [1.0, 0.8, 2.0]
  - [-1.0, 0.8, 2.0]
anchor_points_P:
  - [0.0, 0.0, 0.05]
  - [0.0, 0.0, 0.05]
  - [0.0, 0.0, 0.05]
  - [0.0, 0.0, 0.05]
mass_kg: 1.5
com_P: [0.01, 0.0, -0.01]
inertia_P_about_com:
  - [0.004, 0.0, 0.0]
  - [0.0, 0.004, 0.0]
  - [0.0, 0.0, 0.005]
cable_EA_N: [5000.0]
cable_damping_Ns_per_m: [20.0]
max_tension_N: 100.0
platform_size_m: [0.15, 0.15, 0.1]
initial_pose:
  xyz: [0.2, -0.1, 1.2]
  rxyz_deg: [0.0, 0.0, 20.0]
tension_sensor:
  max_N: 100.0
