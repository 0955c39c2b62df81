# expect: scenario.ideal: expected true or false
ideal: maybe
