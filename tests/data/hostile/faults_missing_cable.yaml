# expect: exit 2 faults[0].cable: required by kind 'winch_stall'
faults:
  - {kind: winch_stall, t_start: 1.0}
