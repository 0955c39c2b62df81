"""desired_pose drives the servo: two desired poses, two end poses, each
within a few millimetres of its goal (ideal model)."""

import numpy as np
import pytest

from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import simulate

GOALS = {
    "paper": None,  # E1's own desired_pose, the paper's X_WP*
    "moved": "desired_pose.xyz=[-0.05, -0.15, 0.40]",
}


@pytest.fixture(scope="module")
def ends():
    """The end pose of E1 (ideal, no slack, no TCA) for each goal."""
    out = {}
    for name, override in GOALS.items():
        overrides = ["ideal=true", "record=false"] + ([override] if override else [])
        scenario = load_scenario("E1", overrides)
        signals, outcome, _ = simulate(scenario)
        assert outcome["status"] == "ok" and outcome["converged"], name
        out[name] = (signals["p_WP"][-1], np.array(scenario.desired_pose.xyz))
    return out


@pytest.mark.parametrize("name", sorted(GOALS))
def test_the_platform_ends_at_its_desired_pose(ends, name):
    p_end, goal = ends[name]
    assert np.linalg.norm(p_end - goal) < 3e-3


def test_two_desired_poses_give_two_end_poses(ends):
    (p_a, goal_a), (p_b, goal_b) = ends["paper"], ends["moved"]
    assert np.linalg.norm(goal_a - goal_b) > 0.05
    np.testing.assert_allclose(p_a - p_b, goal_a - goal_b, atol=5e-3)
