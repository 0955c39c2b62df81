# An example sweep (cdpr-drake sweep e4_kc_slack, the name of this file):
# E4 with the TCA gain k_c and the slack on C1/C2 on a grid, each point with
# 3 Monte-Carlo draws of the model errors (the scenario seed), 6 s runs.
# 4 x 3 x 3 = 36 samples.
name: e4_kc_slack
description: "TCA gain and slack amount on E4, 3 model-error draws each"
scenario: E4
overrides:
  - duration_s=6
grid:
  - key: tca.k_c
    values: [0.01, 0.02, 0.04, 0.08]
  - key: slack_m
    values: [0.02, 0.04, 0.08]
monte_carlo:
  samples: 3
  seed: 7
