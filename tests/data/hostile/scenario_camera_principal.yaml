# expect: exit 2 camera.intrinsics.cx: expected inside the image
camera:
  intrinsics: {cx: 9999.0}
