# expect: exit 2 control characters are not allowed
experiment: [31mred
