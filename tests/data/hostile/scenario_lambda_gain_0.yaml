# expect: exit 2 lambda_gain: expected a positive number
lambda_gain: -0.6
