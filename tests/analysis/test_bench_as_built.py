"""The benchmark of the robot as built measures what it says: each variant
a plant of its own in the same Simulator, the ratios against the
straight-cable plant (speed itself is `make bench`'s)."""

import numpy as np

from analysis.bench import TARGETS, as_built_cost


def test_as_built_cost_times_each_variant_against_the_straight_plant():
    r = as_built_cost(repeat=1)
    names = ("straight", "as_built_law", "pulleys", "sag", "pulleys_and_sag")
    assert all(r[f"{n}_us"] > 0 for n in names)
    assert np.isclose(r["as_built_pulleys_ratio"], r["pulleys_us"] / r["straight_us"])
    assert np.isclose(r["as_built_sag_ratio"], r["sag_us"] / r["straight_us"])
    assert {"as_built_pulleys_ratio", "as_built_sag_ratio"} <= set(TARGETS)
