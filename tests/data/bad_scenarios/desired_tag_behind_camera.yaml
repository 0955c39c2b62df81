# expect: exit 2 camera.X_CdT: the desired tag pose is outside
camera:
  X_CdT:
    xyz: [0.0, 0.0, -0.35]
    rxyz_deg: [180.0, 0.0, 0.0]
