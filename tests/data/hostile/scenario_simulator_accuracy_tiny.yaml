# expect: exit 2 simulator.accuracy: expected 1e-10 to 1
simulator: {accuracy: 1.0e-15}
