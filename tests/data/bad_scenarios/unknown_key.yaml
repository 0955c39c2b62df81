# expect: exit 2 scenario.durration_s: unknown key
durration_s: 2.0
