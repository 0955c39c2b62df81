# expect: exit 2 camera.X_CdT: expected the robot's tag pose in the camera at the start of the track
experiment: tracking
laps: 1
