# expect: exit 2 end.converged_tolerance: expected a positive number
end: {converged_tolerance: 0.0}
