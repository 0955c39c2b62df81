# expect: exit 2 scenario: expected a mapping
- 1
- 2
