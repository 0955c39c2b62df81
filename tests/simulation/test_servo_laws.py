"""Each servo law in the closed loop of Fig. 4, on E1 with the ideal model
(truth = nominal, no noise), against what its equations promise:

- every law: its own error decays exponentially, ‖e(t)‖ ∝ exp(−λ' t), with
  λ' within 15 % of λ = 0.6 (measured about 0.65 for the three: the
  winches' 0.1 s velocity loop multiplies the rate by 1 / (1 − λ · 0.1 s)
  and the half-period hold by about exp(λ T / 2));
- IBVS with L̂ at the current features: the corners move on straight image
  lines (ė = −λ e when L̂ = L);
- PBVS: the camera's origin moves on a straight line in W (v = −λ Rᵀ p_CdC).

The logs hold the features of each law (features_ibvs, features_pbvs) and
its Π (stability_min_eig), which metrics.stability_from_logs recomputes from
meta.json and the signals."""

import argparse

import numpy as np
import pytest

from cdpr_drake.commands import add_all, scenario_from_args
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import run, simulate
from cdpr_drake.simulation.metrics import (
    poses,
    segment_distance,
    stability_from_logs,
)
from cdpr_drake.simulation.run_dir import read_run

LAMBDA = 0.6
# Halfway from E1's initial pose to its desired one: close enough for IBVS
# with L̂ at the current features to reach the goal (from E1's own start it
# ends in a local minimum).
HALFWAY = "initial_pose={xyz: [0.046, -0.041, 0.317], rxyz_deg: [-2.5, -5.0, 18.5]}"
# PBVS does not keep the tag in the image: on E1 it leaves the 640×480 view
# at 1.4 s. The same focal length on a sensor twice as wide keeps it in.
WIDE = "camera.intrinsics={width: 1280, height: 960, cx: 639.5, cy: 479.5}"


def _run(*overrides):
    scenario = load_scenario("E1", ["ideal=true", "record=false", *overrides])
    signals, outcome, handles = simulate(scenario)
    assert outcome["status"] == "ok", outcome
    return signals, handles


def _law_error(signals) -> np.ndarray:
    if "features_ibvs" in signals:
        return signals["features_ibvs"] - signals["features_ibvs_desired"]
    if "features_pbvs" in signals:
        return signals["features_pbvs"]
    return signals["features"] - signals["features_desired"]


def _decay(t, e, t0, t1):
    """(rate, largest deviation of log ‖e‖ from its fitted line) on [t0, t1]."""
    sel = (t >= t0) & (t <= t1)
    log_e = np.log(np.linalg.norm(e[sel], axis=1))
    slope, intercept = np.polyfit(t[sel], log_e, 1)
    return -slope, np.abs(log_e - (slope * t[sel] + intercept)).max()


def _relative_deviation(points, goal) -> float:
    """The largest distance of a path (N, d) from the segment from its start
    to `goal`, over the segment's length."""
    a = points[0]
    return float(segment_distance(points, a, goal).max() / np.linalg.norm(goal - a))


@pytest.mark.parametrize(
    "law, overrides, window",
    [
        ("2.5d", (), (1.0, 9.0)),
        # L̂ at the goal: far from it L*⁺ L is not I, so the rate settles
        # once the platform is within a few cm.
        ("ibvs", (), (5.0, 10.0)),
        ("ibvs", ("servo.ibvs_interaction=current", HALFWAY), (1.0, 9.0)),
        ("pbvs", (WIDE,), (1.0, 9.0)),
    ],
)
def test_the_law_error_decays_exponentially(law, overrides, window):
    signals, handles = _run(f"servo.law={law}", *overrides)
    e = _law_error(signals)
    rate, deviation = _decay(signals["t"], e, *window)
    assert rate == pytest.approx(LAMBDA, rel=0.15)
    assert deviation < 0.05  # log ‖e‖ within 5 % of a straight line
    assert np.linalg.norm(e[-1]) < 0.01 * np.linalg.norm(e[0])
    # The platform ends at the paper's desired pose, whatever the law.
    goal = handles.scenario.desired_pose.xyz
    assert np.linalg.norm(signals["p_WP"][-1] - goal) < 0.005


def test_ibvs_moves_the_corners_on_straight_image_lines():
    signals, _ = _run("servo.law=ibvs", "servo.ibvs_interaction=current", HALFWAY)
    s, s_star = signals["features_ibvs"], signals["features_ibvs_desired"]
    for i in range(4):
        path = s[:, 2 * i : 2 * i + 2]
        # Measured 0.8-3.5 % of each corner's travel.
        assert _relative_deviation(path, s_star[2 * i : 2 * i + 2]) < 0.05, i
    # Π (the 6×6 L̂⁺ L A_d⁻¹ A⁺ Â Â_d) stays near 1 with an exact model.
    assert np.nanmin(signals["stability_min_eig"]) > 0.9


def test_pbvs_moves_the_camera_on_a_straight_line():
    signals, handles = _run("servo.law=pbvs", WIDE)
    X_PC = handles.models.true_X_PC
    p_WC = np.array(
        [(X @ X_PC).translation() for X in poses(signals["p_WP"], signals["quat_WP"])]
    )
    # Measured 1.4 % of the 0.48 m travel (2.0 % for 2½D, 22 % for IBVS).
    assert _relative_deviation(p_WC, p_WC[-1]) < 0.03
    # The image is not what PBVS controls: the tag centre strays (24 %).
    o = signals["image_point"]
    assert _relative_deviation(o, signals["features_desired"][3:5]) > 0.1


@pytest.mark.parametrize("law", ["ibvs", "pbvs"])
def test_the_logs_recompute_the_law_pi(law, tmp_path):
    """stability_from_logs on meta.json and signals.npz gives the Π that the
    run logged, with the law read from the scenario in meta.json."""
    scenario = load_scenario(
        "E4", [f"servo.law={law}", "duration_s=1.0", "record=false", WIDE]
    )
    run_dir = run(scenario, tmp_path / law)
    meta, signals = read_run(run_dir.path)
    assert meta["scenario"]["servo"]["law"] == law
    min_eig, n_taut = stability_from_logs(meta, signals)
    np.testing.assert_allclose(min_eig, signals["stability_min_eig"], rtol=1e-9)
    np.testing.assert_array_equal(n_taut, signals["n_taut"])
    names = {"ibvs": ("features_ibvs", "corner_depths"), "pbvs": ("features_pbvs",)}
    for name in names[law]:
        assert name in signals
    assert signals["features"].shape[1] == 6  # the 2½D features, as for 2.5d


def _parser() -> argparse.ArgumentParser:
    """The subcommands' parser, raising instead of exiting on bad input."""
    parser = argparse.ArgumentParser(exit_on_error=False)
    add_all(parser.add_subparsers(dest="command"))
    return parser


def test_the_law_flag_and_a_bad_law():
    args = _parser().parse_args(["run", "E1", "--law", "pbvs"])
    assert scenario_from_args(args).servo.law == "pbvs"
    args = _parser().parse_args(["run", "E1"])
    assert scenario_from_args(args).servo.law == "2.5d"
    with pytest.raises(ConfigError, match=r"^servo\.law: expected one of"):
        load_scenario("E1", ["servo.law=ibvs2"])
    with pytest.raises(ConfigError, match=r"^servo\.ibvs_interaction"):
        load_scenario("E1", ["servo.ibvs_interaction=goal"])
    with pytest.raises((argparse.ArgumentError, SystemExit)):
        _parser().parse_args(["run", "E1", "--law", "vs"])
