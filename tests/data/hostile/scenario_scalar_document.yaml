# expect: exit 2 scenario: expected a mapping
just a string
