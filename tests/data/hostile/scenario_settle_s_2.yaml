# expect: exit 2 scenario.settle_s: expected a finite number, got nan
settle_s: .nan
