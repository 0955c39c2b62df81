# expect: exit 2 scenario.tca.gain: unknown key
tca:
  <<: {gain: 1.0}
