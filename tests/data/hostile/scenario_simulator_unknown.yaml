# expect: exit 2 scenario.simulator.use_magic: unknown key
simulator: {use_magic: true}
