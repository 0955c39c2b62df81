# expect: exit 2 scenario.duration_s: alias *nowhere before any anchor &nowhere
duration_s: *nowhere
