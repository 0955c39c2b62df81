# expect: scenario.slack_cables: expected a list
slack_cables: 1
