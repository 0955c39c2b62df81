# expect: scenario.slack_cables[1]: expected a whole number
slack_cables: [1, two]
