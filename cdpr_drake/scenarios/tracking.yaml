# Zake et al., ICRA 2021, Sec. IV-D: the platform follows a tag carried by a
# mobile robot round a closed track, for hours (the paper: classic VS failed
# by cable slack in lap 29, VS + TCA still worked after 700 laps, > 180 min).
# Loaded by cdpr_drake.tracking.load_tracking_scenario (a TrackingScenario);
# initial_pose and desired_pose are derived from the track's start.
experiment: tracking
description: "2.5D VS tracking a mobile robot on an elliptic track, known tag on the floor"
laps: 700
# A cap; the run normally ends after `laps` laps.
duration_s: 86400.0
# The tag moves: a larger gain than the point-to-point experiments keeps the
# tracking lag (speed / lambda, about 3.5 cm) and the image error small.
lambda_gain: 1.5
slack_m: 0.0
log_rate_hz: 5.0
camera:
  # The robot's tag (id 0) about 30 cm under the camera, near the image
  # centre, with the platform level: X_CT at X_WP = [0, 0, 0.40 m; 0, 0, 0]
  # for a tag at the camera's x, y, 5 cm above the floor.
  X_CdT:
    xyz: [-0.0074, -0.0018, 0.2981]
    rxyz_deg: [-179.649, 1.426, -179.044]
track:
  shape: ellipse
  # Centred so that the platform's path is centred under the frame (the
  # camera is 17 cm off the platform's centre).
  center_xy: [-0.1254, 0.1172]
  semi_axes_m: [0.15, 0.10]
  height_m: 0.05
  # About 15 s a lap, as the paper's 700 laps in just over 180 min.
  speed_m_per_s: 0.0529
  yaw_deg: 0.0
  start_phase: 0.0
fixed_tag:
  enabled: true
  tag_id: 1
  # On the floor, 18 cm beyond the track's +x end: in view over about a
  # quarter of each lap.
  X_WT:
    xyz: [0.2046, 0.1172, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  margin_px: 10.0
stability_lost_timeout_s: 2.0
stability_check_period_s: 0.2
end:
  # The target is lost for good when it leaves the image (the robot moves on).
  target_lost_timeout_s: 0.2
chunk_rows: 1000
