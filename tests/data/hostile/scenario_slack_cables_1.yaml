# expect: exit 2 slack_cables: expected cable numbers 1 to 8, got 0
slack_cables: [0]
