# expect: exit 2 scenario.faults
faults: {kind: cable_break}
