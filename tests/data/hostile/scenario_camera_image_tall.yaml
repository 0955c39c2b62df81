# expect: exit 2 camera.intrinsics.height: expected at most 4096 px
camera:
  intrinsics: {height: 5000, cy: 2500.0}
