# expect: exit 2 camera.intrinsics.fx: expected 28 to 3.67e+04 px, a field of view of 1 to 170 deg over 640 px (what the renderer projects), got 0.001
camera:
  intrinsics: {fx: 1.0e-3}
