# expect: exit 1 unstable
experiment: too_fast
duration_s: 0.2
settle_s: 0.2
end: {max_speed_m_per_s: 1.0e-6}
