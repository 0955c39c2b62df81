# expect: exit 2 scenario: expected a mapping
- duration_s
- 2.0
