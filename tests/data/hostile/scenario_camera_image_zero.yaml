# expect: exit 2 camera.intrinsics.width: expected a whole number ≥ 1
camera:
  intrinsics: {width: 0}
