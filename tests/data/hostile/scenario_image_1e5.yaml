# expect: exit 2 camera.intrinsics.width: expected at most 4096 px
camera:
  mode: rendered
  intrinsics: {width: 100000, height: 100000, cx: 5e4, cy: 5e4}
