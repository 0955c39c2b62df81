# expect: scenario.tca: expected a mapping
tca: 3
