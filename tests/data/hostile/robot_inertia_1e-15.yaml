# expect: exit 2 robot.inertia_P_about_com: the platform's fastest cable mode
name: acrobot
exit_points_W:
- [-0.4725, -0.5275, 1.165]
- [-0.5225, -0.4675, 1.165]
- [-0.5225, 0.4725, 1.165]
- [-0.4725, 0.5275, 1.165]
- [0.4675, 0.5275, 1.165]
- [0.5175, 0.4725, 1.165]
- [0.5225, -0.4725, 1.165]
- [0.4675, -0.5225, 1.165]
anchor_points_P:
- [0.0774, -0.085, 0.0344]
- [-0.09, 0.072, -0.0339]
- [-0.09, -0.073, 0.0344]
- [0.0752, 0.085, -0.035]
- [-0.0829, 0.085, 0.035]
- [0.09, -0.073, -0.0344]
- [0.0895, 0.0744, 0.0344]
- [-0.0747, -0.085, -0.0344]
mass_kg: 3.5
com_P: [0.0, 0.0, 0.0]
inertia_P_about_com:
- [1e-15, 0.0, 0.0]
- [0.0, 1e-15, 0.0]
- [0.0, 0.0, 1e-15]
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
