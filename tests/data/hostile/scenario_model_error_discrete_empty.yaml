# expect: exit 2 model_errors.cable_EA_scale.values: expected at least one value
model_errors:
  cable_EA_scale: !UniformDiscrete {values: []}
