# expect: exit 2 camera.X_PC.xyz[0]: expected a finite number
camera:
  X_PC: {xyz: [.nan, 0, 0], rxyz_deg: [0, 0, 0]}
