# expect: exit 2 cdpr-drake: error: scenario: cannot read file
scenario: missing_scenario.yaml
