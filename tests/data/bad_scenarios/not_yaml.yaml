# expect: exit 2 scenario: not valid YAML
duration_s: [1, 2
