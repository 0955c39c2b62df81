# expect: exit 2 scenario.slack_cables[1]: expected a whole number
slack_cables: [1, two]
