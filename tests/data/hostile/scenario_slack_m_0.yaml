# expect: exit 2 slack_m: expected a length ≥ 0 m
slack_m: -0.01
