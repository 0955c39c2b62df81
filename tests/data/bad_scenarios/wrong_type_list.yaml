# expect: exit 2 scenario.slack_cables: expected a list
slack_cables: 1
