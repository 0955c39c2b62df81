# expect: exit 2 scenario: not valid YAML (while scanning
camera:
	mode: geometric
