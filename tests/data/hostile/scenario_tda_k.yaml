# expect: exit 2 tda.k: expected below l / (EA T)
tension_management: tda
tda: {k: 1.0}
