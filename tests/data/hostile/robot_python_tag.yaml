# expect: exit 2 robot.mass_kg: tag !!python/object/apply:os.getcwd is not allowed
mass_kg: !!python/object/apply:os.getcwd []
