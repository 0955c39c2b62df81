# E4 on CoGiRo as CASPR's model gives it (robots/cogiro_caspr.yaml): 2.5D VS
# + TCA, slack added on C1 and C2. Camera, tag, goal, tau_t, pretension and
# the TCA's gain are those of the rule for any robot (model/robot_setup.py,
# e4_like_scenario with CASPR's force_min of 100 N), written out here so that
# the file can be read and edited:
# - camera under the middle of the anchors' box, at its lowest face, optical
#   axis down; a 40 cm tag on the floor straight under it;
# - goal: the initial pose moved 0.75 m along the -x -y diagonal and turned
#   5 deg about the vertical, the first move of the rule whose straight path
#   stays in the static feasible workspace above tau_t with the tag 40 px
#   inside the image;
# - tau_t = 100 N (force_min); the TDA pretension closest to
#   tau_t + m g / 8 = 211.7 N per cable; k_c tau_t = 0.088 m/s, the speed at
#   which one TCA period of winding in past taut adds m g / 4 to a cable of
#   the mean stiffness. The rule's slack (what k_c tau_t winds in in 1 s) is
#   8.8 cm; this file takes E4's 4 cm, the future-work study both.
experiment: cogiro_caspr_E4
description: "CoGiRo (CASPR's model): 2.5D VS + TCA, 4 cm slack on C1 and C2"
robot: cogiro_caspr
duration_s: 15.0
initial_pose:
  xyz: [0.0, 0.0, 2.0]
  rxyz_deg: [0.0, 0.0, 0.0]
desired_pose:
  xyz: [-0.52963, -0.52963, 2.0]
  rxyz_deg: [0.0, 0.0, 5.0]
camera:
  X_PC:
    xyz: [-0.00325, 0.0, -0.0007]
    rxyz_deg: [180.0, 0.0, 0.0]
  X_WT:
    xyz: [-0.00325, 0.0, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  tag_size_m: 0.4
slack_cables: [1, 2]
slack_m: 0.04
pretension: tda
pretension_min_N: 100.0
tda:
  tau_ref_N: 211.6598725
tca:
  enabled: true
  rate_hz: 25.0
  tau_threshold_N: 100.0
  k_c: 0.00088187
end:
  max_speed_m_per_s: 12.4835
