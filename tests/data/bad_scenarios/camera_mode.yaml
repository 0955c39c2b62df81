# expect: exit 2 camera.mode: expected 'geometric' or 'rendered'
camera:
  mode: fisheye
