# expect: scenario: not valid YAML
duration_s: [1, 2
