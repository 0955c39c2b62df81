# expect: exit 2 experiment: expected a name
experiment: ''
