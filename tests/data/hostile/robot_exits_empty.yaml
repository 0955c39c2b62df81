# expect: exit 2 robot.exit_points_W: expected at least 1 cable, got 0
name: acrobot
exit_points_W: []
anchor_points_P: []
mass_kg: 3.5
com_P: [0.0, 0.0, 0.0]
inertia_P_about_com:
- [0.009858, 0.0, 0.0]
- [0.0, 0.010879, 0.0]
- [0.0, 0.0, 0.017879]
cable_EA_N: [5000.0]
cable_damping_Ns_per_m: [20.0]
max_tension_N: 75.0
platform_size_m: [0.18, 0.17, 0.07]
initial_pose:
  xyz: [0.202, 0.118, 0.268]
  rxyz_deg: [-18.0, 10.0, 4.0]
plant_demo:
  first_cables: [1, 2]
  first_m: 0.04
  move_m: [0.03, -0.03, 0.03]
  second_cables: [5, 6]
  second_m: 0.03
winch: {max_velocity_m_per_s: 0.5, max_acceleration_m_per_s2: 5.0, time_constant_s: 0.1}
tension_sensor: {min_N: -25.0, max_N: 75.0, accuracy_N: 0.24, repeatability_N: 0.01}
