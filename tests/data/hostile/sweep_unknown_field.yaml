# expect: exit 2 sweep.gird: unknown key
gird: []
