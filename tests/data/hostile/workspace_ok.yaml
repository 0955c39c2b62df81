# expect: exit 0
# ACROBOT, the 8-cable suspended CDPR of IRT Jules Verne used by Zake et al.
# (ICRA 2021). Geometry from the public ACROBOT model of the CASPR project
# (Gagliardini, Caro, Gouttefarde, Girin, ICRA 2015).
#
# World W: origin at the centre of the 1.2 m frame's floor (CASPR's x, y
# shifted by -0.5675 m), +z up. Platform P: origin at the centre of the
# platform box. CASPR's anchor points belong to a larger platform; they are
# centred and scaled per axis to the paper's 0.18 x 0.17 x 0.07 m platform.
name: acrobot
exit_points_W:
  - [-0.4725, -0.5275, 1.165]   # A1
  - [-0.5225, -0.4675, 1.165]   # A2
  - [-0.5225, 0.4725, 1.165]    # A3
  - [-0.4725, 0.5275, 1.165]    # A4
  - [0.4675, 0.5275, 1.165]     # A5
  - [0.5175, 0.4725, 1.165]     # A6
  - [0.5225, -0.4725, 1.165]    # A7
  - [0.4675, -0.5225, 1.165]    # A8
anchor_points_P:
  - [0.0774, -0.0850, 0.0344]   # B1
  - [-0.0900, 0.0720, -0.0339]  # B2
  - [-0.0900, -0.0730, 0.0344]  # B3
  - [0.0752, 0.0850, -0.0350]   # B4
  - [-0.0829, 0.0850, 0.0350]   # B5
  - [0.0900, -0.0730, -0.0344]  # B6
  - [0.0895, 0.0744, 0.0344]    # B7
  - [-0.0747, -0.0850, -0.0344] # B8
# Paper: 3.5 kg. A uniform 0.18 x 0.17 x 0.07 m box, CoM at its centre.
mass_kg: 3.5
com_P: [0.0, 0.0, 0.0]
inertia_P_about_com:
  - [0.009858, 0.0, 0.0]
  - [0.0, 0.010879, 0.0]
  - [0.0, 0.0, 0.017879]
# Effective axial stiffness of one cable path, N. Dyneema SK78 2 mm rope alone
# has EA ~ 1e5 N, but the platform feels the rope in series with drums,
# pulleys, sensors and frame. At 7.5e4 N even the no-slack experiment E1 jerks
# six cables slack; near 5e3 N the closed loop shows the paper's behaviour
# (docs/notes.md, section 4). It sets the cable mode near 100 rad/s.
cable_EA_N: [5000.0]
# Viscous damping along the cable, acting only while it is taut.
cable_damping_Ns_per_m: [20.0]
# The tension sensors saturate at 75 N.
max_tension_N: 75.0
platform_size_m: [0.18, 0.17, 0.07]
# The paper's initial pose (Sec. IV-B): where plant-demo starts, and a
# scenario on this robot that sets no initial_pose of its own.
initial_pose:
  xyz: [0.202, 0.118, 0.268]
  rxyz_deg: [-18.0, 10.0, 4.0]
# The plant demo's winch profile (cdpr_drake/assembly/plant_demo.py): C1, C2
# paid out by 4 cm (they go slack) and back in, the lengths following a 3 cm
# move in x, -y, z, then C5, C6 paid out by 3 cm (the platform swings towards
# them and C1, C2 go slack instead: a slack transfer) and back in.
plant_demo:
  first_cables: [1, 2]
  first_m: 0.04
  move_m: [0.03, -0.03, 0.03]
  second_cables: [5, 6]
  second_m: 0.03
winch:
  max_velocity_m_per_s: 0.5
  max_acceleration_m_per_s2: 5.0
  # Without a velocity loop, a step in the commanded velocity at t = 0 yanks
  # the platform and slackens cables dynamically.
  time_constant_s: 0.1
tension_sensor:
  min_N: -25.0
  max_N: 75.0
  accuracy_N: 0.24
  repeatability_N: 0.01
