# expect: exit 2 scenario.camera.intrinsics.fx: expected a finite number, got nan
camera:
  intrinsics: {fx: .nan}
