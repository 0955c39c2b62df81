# expect: exit 2 robot: cannot read file
name: ÿþ
