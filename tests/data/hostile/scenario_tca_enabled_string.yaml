# expect: exit 2 scenario.tca.enabled: expected true or false, got 'maybe'
tca: {enabled: maybe}
