# expect: exit 2 seed: expected a whole number
seed: 1.5
