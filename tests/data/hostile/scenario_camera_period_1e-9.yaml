# expect: exit 2 camera.period_s: expected at least 0.001 s
camera: {period_s: 1e-9}
