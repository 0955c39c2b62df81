# expect: exit 2 scenario.faults[0].when: unknown key
faults:
  - {kind: cable_break, cable: 1, when: 2.0}
