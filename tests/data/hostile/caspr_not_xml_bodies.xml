<!-- expect: exit 2 not well-formed XML (syntax error -->
mass: 1.0
