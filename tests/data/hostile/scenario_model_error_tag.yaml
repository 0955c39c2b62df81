# expect: exit 2 scenario.model_errors.cable_EA_scale: tag !Poisson is not allowed
model_errors:
  cable_EA_scale: !Poisson {lam: 1.0}
