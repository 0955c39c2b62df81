# expect: exit 2 model_errors.exit_point_error_m.max: expected ≥ min
model_errors:
  exit_point_error_m: !Uniform {min: 0.01, max: -0.01}
