# expect: exit 2 scenario.experiment: tag !!python/name:os.system is not allowed
experiment: !!python/name:os.system
