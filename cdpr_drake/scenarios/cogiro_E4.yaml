# E4 on the CoGiRo-class robot (robots/cogiro.yaml): 2.5D VS + TCA, 4 cm
# slack added on C1 and C2.
#
# Poses: a 2.1 m move across the middle of the 15 x 11 m frame, within the
# +-10 deg a suspended robot of this size tilts comfortably; the straight
# path stays in the static feasible workspace up to tau_lb = 277 N
# (cdpr_drake.workspace.largest_feasible_tau_lb, tensions <= 4000 N).
# Camera: 45 cm under the platform centre (at its bottom face), optical axis
# down. Tag: a 30 cm AprilTag on the floor, face up, under the middle of the
# camera's path. The servo's goal X_CdT = (X_WP* X_PC)^-1 X_WT comes from
# desired_pose (Scenario.validate), so the servo ends there; along the
# straight path the corners stay >= 100 px inside the image, the tag 65-80 px
# wide.
experiment: cogiro_E4
description: "CoGiRo-class robot: 2.5D VS + TCA, 4 cm slack on C1 and C2"
robot: cogiro
duration_s: 10.0
initial_pose:
  xyz: [1.0, 0.6, 1.8]
  rxyz_deg: [-8.0, 5.0, 4.0]
desired_pose:
  xyz: [-0.6, -0.7, 2.4]
  rxyz_deg: [6.0, -8.0, 15.0]
camera:
  X_PC:
    xyz: [0.1, -0.05, -0.45]
    rxyz_deg: [180.0, 0.0, 0.0]
  X_WT:
    xyz: [0.32, -0.093, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  tag_size_m: 0.3
slack_cables: [1, 2]
slack_m: 0.04
pretension_min_N: 100.0
tca:
  enabled: true
  rate_hz: 25.0
  # The paper's 1 N would be 0.1 % of this platform's weight and below the
  # sensors' 2.5 N accuracy. The path stays feasible up to 277 N; 100 N keeps
  # the static feasible workspace large and is 40 sensor accuracies.
  tau_threshold_N: 100.0
  # k_c tau_t = 0.05 m/s: the largest correction, on a fully slack cable,
  # as ACROBOT's 0.04 m/(N s) x 1 N.
  k_c: 0.0005
end:
  # 2.5D VS starts at lambda |e|, about 1.3 m/s for this 2.1 m move: normal
  # for a robot of this size, so "unstable" starts well above it.
  max_speed_m_per_s: 3.0
