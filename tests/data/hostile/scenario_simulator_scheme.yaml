# expect: exit 2 simulator.integration_scheme: expected one of
simulator: {integration_scheme: magic}
