# expect: exit 2 overrides: scenario.tca.k_c: expected a number, got 'x'
overrides: [tca.k_c=x]
