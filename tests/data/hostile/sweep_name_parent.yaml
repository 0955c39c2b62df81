# expect: exit 2 sweep.name: expected a name, not a path
name: ../../escaped
