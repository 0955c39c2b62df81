# expect: exit 2 tension_management: expected one of
tension_management: both
