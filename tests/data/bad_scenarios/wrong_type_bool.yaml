# expect: exit 2 scenario.ideal: expected true or false
ideal: maybe
