# expect: exit 2 scenario.lambda_gain: expected a finite number
lambda_gain: .inf
