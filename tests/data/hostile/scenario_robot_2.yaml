# expect: exit 2 robot: cannot read file /dev/zero (not a regular file)
robot: /dev/zero
