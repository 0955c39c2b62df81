# expect: exit 2 scenario.slack_cables[0]: expected a whole number, got True
slack_cables: [true]
