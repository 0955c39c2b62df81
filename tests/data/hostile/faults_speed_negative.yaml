# expect: exit 2 faults[0].max_velocity_m_per_s: expected a speed ≥ 0 m/s
faults:
  - {kind: winch_saturation, cable: 1, max_velocity_m_per_s: -1.0}
