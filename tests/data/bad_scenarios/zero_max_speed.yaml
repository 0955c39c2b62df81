# expect: exit 2 end.max_speed_m_per_s: expected a positive number
end:
  max_speed_m_per_s: 0.0
