# expect: exit 2 tca.rate_hz: expected 25 to 512 Hz
tca:
  rate_hz: 1000.0
