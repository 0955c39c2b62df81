# expect: exit 2 scenario: not valid YAML (while parsing a flow mapping
camera: {mode: geometric
