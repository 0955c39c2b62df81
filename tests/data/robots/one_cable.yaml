# A platform on one cable (a pendulum): test robot for any number of cables.
name: one_cable
exit_points_W:
  - [0.0, 0.0, 2.0]
anchor_points_P:
  - [0.0, 0.0, 0.05]
mass_kg: 2.0
com_P: [0.0, 0.0, 0.0]
# A uniform 0.2 x 0.2 x 0.1 m box.
inertia_P_about_com:
  - [0.008333, 0.0, 0.0]
  - [0.0, 0.008333, 0.0]
  - [0.0, 0.0, 0.013333]
cable_EA_N: [5000.0]
cable_damping_Ns_per_m: [20.0]
max_tension_N: 100.0
platform_size_m: [0.2, 0.2, 0.1]
# Off the vertical under the exit point and tilted: no pose the cable holds.
initial_pose:
  xyz: [0.1, 0.05, 1.0]
  rxyz_deg: [10.0, -5.0, 0.0]
tension_sensor:
  max_N: 100.0
