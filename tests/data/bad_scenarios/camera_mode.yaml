# expect: camera.mode: expected 'geometric' or 'rendered'
camera:
  mode: fisheye
