# expect: exit 2 camera.pixel_noise_std_px: expected a number ≥ 0
camera: {pixel_noise_std_px: -1.0}
