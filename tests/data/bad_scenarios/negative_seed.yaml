# expect: exit 2 seed: expected 0 to 2**32 - 1, got -1
seed: -1
