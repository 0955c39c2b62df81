# expect: exit 2 scenario: experiment: expected one of
scenario: E9
