# expect: exit 2 scenario.seed: expected a whole number
seed: 1.5
