# expect: exit 2 model_errors.cable_EA_scale.stddev: expected a number ≥ 0
model_errors:
  cable_EA_scale: !Gaussian {mean: 1.0, stddev: -0.1}
