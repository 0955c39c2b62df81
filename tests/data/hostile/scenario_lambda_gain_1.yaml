# expect: exit 2 scenario.lambda_gain: expected a finite number, got inf
lambda_gain: .inf
