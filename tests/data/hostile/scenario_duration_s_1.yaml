# expect: exit 2 duration_s: expected a finite number
duration_s: .inf
