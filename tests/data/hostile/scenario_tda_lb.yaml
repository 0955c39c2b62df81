# expect: exit 2 tda.tau_lb_N: expected below the cables' maximum tension
tension_management: tda
tda: {tau_lb_N: 100.0}
