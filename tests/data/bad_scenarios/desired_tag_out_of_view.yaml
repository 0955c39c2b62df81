# expect: exit 2 camera.X_CdT: the desired tag pose is outside the 640×480 px field of view
camera:
  X_CdT:
    xyz: [0.5, 0.0, 0.35]
    rxyz_deg: [180.0, 0.0, 0.0]
