# expect: exit 2 sweep.name: expected a name
name: ''
