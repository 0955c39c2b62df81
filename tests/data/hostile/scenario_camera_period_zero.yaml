# expect: exit 2 camera.period_s: expected a positive number
camera: {period_s: 0.0}
