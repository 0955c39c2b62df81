# expect: exit 2 scenario.tca: expected a mapping
tca: 3
