# expect: exit 2 experiment: expected a name, not a path
experiment: 'a\\b'
