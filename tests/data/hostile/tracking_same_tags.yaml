# expect: exit 2 fixed_tag.tag_id: expected an id other than the robot's tag
experiment: tracking
description: 2.5D VS tracking a mobile robot on an elliptic track, known tag on the
  floor
laps: 700
duration_s: 86400.0
lambda_gain: 1.5
slack_m: 0.0
log_rate_hz: 5.0
camera:
  X_CdT:
    xyz: [-0.0074, -0.0018, 0.2981]
    rxyz_deg: [-179.649, 1.426, -179.044]
track:
  shape: ellipse
  center_xy: [-0.1254, 0.1172]
  semi_axes_m: [0.15, 0.1]
  height_m: 0.05
  speed_m_per_s: 0.0529
  yaw_deg: 0.0
  start_phase: 0.0
fixed_tag:
  enabled: true
  tag_id: 0
  X_WT:
    xyz: [0.2046, 0.1172, 0.0]
    rxyz_deg: [0.0, 0.0, 0.0]
  margin_px: 10.0
stability_lost_timeout_s: 2.0
stability_check_period_s: 0.2
end: {target_lost_timeout_s: 0.2}
chunk_rows: 1000
