# Zake et al., ICRA 2021, Sec. IV-B, experiment E3: 2.5D VS, 4 cm slack on C1 and C2.
# Everything not written here takes the defaults of cdpr_drake.scenario.Scenario
# (the paper's initial pose, desired pose, 25 Hz loop, tau_t = 1 N,
# k_c = 0.04 m/(N s), realistic model errors).
experiment: E3
description: "2.5D VS, 4 cm slack on C1 and C2"
duration_s: 10.0
slack_cables: [1, 2]
slack_m: 0.04
tca:
  enabled: false
