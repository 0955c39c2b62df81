# expect: exit 2 scenario.tca.kc: unknown key
tca:
  kc: 0.1
