# expect: exit 2 scenario.faults[0]: expected a mapping
faults: [cable_break]
