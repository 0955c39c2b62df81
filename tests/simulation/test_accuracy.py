"""Accuracy is not traded for speed: E4 with the scenario's own
integrator against a tight-tolerance reference run, over the whole run."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import simulate

REFERENCE = SimulatorConfig(
    integration_scheme="runge_kutta5", accuracy=1e-9, max_step_size=0.01
)


def _pose_errors(a, b):
    """Largest position (m) and rotation (deg) differences between two runs'
    logged platform poses."""
    assert np.array_equal(a["t"], b["t"])
    dp = np.linalg.norm(a["p_WP"] - b["p_WP"], axis=1).max()
    dots = np.abs(np.sum(a["quat_WP"] * b["quat_WP"], axis=1)).clip(0.0, 1.0)
    return dp, np.degrees(2.0 * np.arccos(dots)).max()


def test_e4_trajectory_matches_a_tight_reference():
    scenario = load_scenario("E4", ["camera.mode=geometric", "record=false"])
    signals, outcome, _ = simulate(scenario)
    reference = dataclasses.replace(scenario, simulator=REFERENCE)
    ref_signals, ref_outcome, _ = simulate(reference)
    assert outcome["status"] == ref_outcome["status"] == "ok"
    assert signals["t"][-1] == pytest.approx(scenario.duration_s)
    # The reference really is tighter: many more derivative evaluations.
    assert (
        ref_outcome["num_derivative_evaluations"]
        > 4 * outcome["num_derivative_evaluations"]
    )
    dp, dtheta = _pose_errors(signals, ref_signals)
    assert dp <= 0.5e-3, f"platform position differs by {1e3 * dp:.3f} mm"
    assert dtheta <= 0.05, f"platform orientation differs by {dtheta:.4f} deg"
