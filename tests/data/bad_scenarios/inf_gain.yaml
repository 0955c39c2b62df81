# expect: scenario.lambda_gain: expected a finite number
lambda_gain: .inf
