# expect: simulator.integration_scheme: expected one of
simulator:
  integration_scheme: magic
