# expect: exit 0
name: one
scenario: scenario_ok_short.yaml
