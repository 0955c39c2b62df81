# The paper's Sec. IV-D (a tag carried by a mobile robot round a closed
# track) on CoGiRo as CASPR's model gives it (robots/cogiro_caspr.yaml).
# Loaded by cdpr_drake.model.tracking.load_tracking_scenario; initial_pose
# and desired_pose are derived from the track's start.
#
# Camera, tag size, tau_t, pretension and the TCA's gain are those of
# cogiro_caspr_E4 (the rule for any robot). The track is the built-in
# tracking scenario's scaled by 10, as CoGiRo's frame is about 12 times
# ACROBOT's: a 3 x 2 m ellipse at the built-in 15 s a lap (0.53 m/s); the
# robot's tag rides 0.3 m above the floor, 1.7 m under the camera, and the
# fixed tag lies on the floor 0.8 m beyond the track's +x end. The tracking
# lag, speed / lambda, is then about 35 cm (80 px), well inside the image.
experiment: tracking_cogiro
description: "2.5D VS + TCA on CoGiRo (CASPR's model) tracking a mobile robot's tag"
robot: cogiro_caspr
laps: 20
duration_s: 86400.0
lambda_gain: 1.5
slack_m: 0.0
log_rate_hz: 5.0
pretension: tda
pretension_min_N: 100.0
tda:
  tau_ref_N: 211.6598725
tca:
  enabled: true
  rate_hz: 25.0
  tau_threshold_N: 100.0
  k_c: 0.00088187
camera:
  X_PC:
    xyz: [-0.00325, 0.0, -0.0007]
    rxyz_deg: [180.0, 0.0, 0.0]
  X_CdT:
    xyz: [0.0, 0.0, 1.7]
    rxyz_deg: [180.0, 0.0, 0.0]
  tag_size_m: 0.4
track:
  shape: ellipse
  center_xy: [0.0, 0.0]
  semi_axes_m: [1.5, 1.0]
  height_m: 0.3
  speed_m_per_s: 0.53
  yaw_deg: 0.0
  start_phase: 0.0
fixed_tag:
  enabled: true
  tag_id: 1
  X_WT:
    xyz: [2.3, 0.0, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  margin_px: 10.0
stability_lost_timeout_s: 2.0
stability_check_period_s: 0.2
end:
  target_lost_timeout_s: 0.2
  max_speed_m_per_s: 12.4835
chunk_rows: 1000
