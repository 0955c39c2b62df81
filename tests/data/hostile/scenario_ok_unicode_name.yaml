# expect: exit 0
experiment: essai-é
duration_s: 0.2
settle_s: 0.2
