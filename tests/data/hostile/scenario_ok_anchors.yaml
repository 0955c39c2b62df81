# expect: exit 0
experiment: anchors
duration_s: &t 0.2
settle_s: *t
