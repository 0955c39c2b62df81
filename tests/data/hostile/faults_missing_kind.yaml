# expect: exit 2 faults[0].kind: expected one of
faults:
  - {t_start: 1.0}
