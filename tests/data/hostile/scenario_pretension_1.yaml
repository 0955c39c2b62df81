# expect: exit 2 pretension: expected 'maxmin' or 'tda'
pretension: magic
