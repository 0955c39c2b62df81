# expect: exit 2 scenario.duration_s: tag !!python/object/apply:os.system is not allowed
duration_s: !!python/object/apply:os.system ['echo pwned']
