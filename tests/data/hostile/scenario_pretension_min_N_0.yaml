# expect: exit 2 pretension_min_N: expected below the cables' maximum tension
pretension_min_N: 1.0e+6
