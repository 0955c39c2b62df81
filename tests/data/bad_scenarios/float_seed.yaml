# expect: scenario.seed: expected a whole number
seed: 1.5
