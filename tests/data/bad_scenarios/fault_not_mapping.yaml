# expect: scenario.faults[0]: expected a mapping
faults: [cable_break]
