"""The whole Fig. 4 diagram: its blocks, then closed-loop runs of E1–E6."""

from importlib import resources

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.assembly.closed_loop import FIG4_BLOCKS, desired_features, make_diagram
from cdpr_drake.model.features import features_from_pose
from cdpr_drake.model.scenario import load_scenario, make_models
from cdpr_drake.simulation.closed_loop import simulate
from cdpr_drake.simulation.run_dir import RUN_SIGNALS
from cdpr_drake.systems.stability import StabilityMonitor


def test_diagram_has_the_blocks_of_fig4():
    diagram, _ = make_diagram(load_scenario("E4"))
    names = {s.get_name() for s in diagram.GetSystems()}
    assert set(FIG4_BLOCKS) <= names


def test_desired_features_are_the_papers_image_point():
    s_star = desired_features(load_scenario("E4"))
    np.testing.assert_allclose(s_star[[0, 1, 2, 5]], 0.0, atol=1e-12)
    # o* of the paper, reproduced by the desired tag pose.
    np.testing.assert_allclose(s_star[3:5], [-0.39, 0.33], atol=0.02)


def test_stability_monitor_alone():
    scenario = load_scenario("E4", ["ideal=true"])
    models = make_models(scenario)
    monitor = StabilityMonitor(models, scenario)
    context = monitor.CreateDefaultContext()
    X_WP = scenario.initial_pose.to_rigid_transform()
    X_CT = (
        models.true_X_PC.inverse() @ X_WP.inverse() @ scenario.camera.X_WT_transform()
    )
    s, Z, tu = features_from_pose(X_CT, scenario.camera.X_CdT_transform())
    monitor.X_WP_input.FixValue(context, X_WP)
    monitor.X_WP_hat_input.FixValue(context, X_WP)
    monitor.features_input.FixValue(context, s)
    monitor.depth_input.FixValue(context, [Z])
    monitor.theta_u_CdC_input.FixValue(context, tu)
    monitor.tension_measured_input.FixValue(context, np.full(8, 5.0))
    min_eig, n_taut = monitor.stability_output.Eval(context)
    assert min_eig == pytest.approx(1.0) and n_taut == 8  # perfect model: Π = I
    tau = np.full(8, 5.0)
    tau[[0, 1, 4]] = 0.2  # three slack: A loses rank, Π > 0 is lost
    monitor.tension_measured_input.FixValue(context, tau)
    min_eig, n_taut = monitor.stability_output.Eval(context)
    assert min_eig <= 1e-9 and n_taut == 5


def _camera_path(signals, X_PC):
    return np.array(
        [
            RigidTransform(RotationMatrix(Quaternion(q)), p)
            .multiply(X_PC)
            .translation()
            for q, p in zip(signals["quat_WP"], signals["p_WP"], strict=True)
        ]
    )


def _relative_deviation(path, end):
    """Largest distance of a path from the segment path[0] → end, over its
    length."""
    a = path[0]
    d = end - a
    L = np.linalg.norm(d)
    rel = path - a
    if path.shape[1] == 2:
        dist = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / L
    else:
        dist = np.linalg.norm(np.cross(d / L, rel), axis=1)
    return dist.max() / L


def _run(name, *overrides):
    return simulate(load_scenario(name, list(overrides)))


@pytest.fixture(scope="module")
def e1_ideal():
    return _run("E1", "ideal=true")


def test_e1_ideal_decays_exponentially_at_rate_lambda(e1_ideal):
    signals, outcome, _ = e1_ideal
    t = signals["t"]
    e = np.linalg.norm(signals["features"] - signals["features_desired"], axis=1)
    window = (t > 0.5) & (t < 7.0)
    rate = -np.polyfit(t[window], np.log(e[window]), 1)[0]
    assert rate == pytest.approx(0.6, rel=0.10)
    assert outcome["converged"]


def test_e1_ideal_moves_on_straight_lines(e1_ideal):
    """2½D VS moves the tag centre on a straight line in the image and the
    camera on one in W (Sec. II). With the default 0.1 s winch velocity loop
    the lag bends both by about 2 % of their length (see the next test)."""
    signals, _, h = e1_ideal
    o_star = signals["features_desired"][3:5]
    assert _relative_deviation(signals["image_point"], o_star) < 0.025
    camera = _camera_path(signals, h.models.true_X_PC)
    assert _relative_deviation(camera, camera[-1]) < 0.025


def test_e1_ideal_with_a_fast_winch_loop_is_straight_to_1_percent(tmp_path):
    text = (resources.files("cdpr_drake") / "robots" / "acrobot.yaml").read_text()
    fast = tmp_path / "fast_winch.yaml"
    fast.write_text(text.replace("time_constant_s: 0.1", "time_constant_s: 0.02"))
    signals, _, h = _run("E1", "ideal=true", f"robot={fast}")
    o_star = signals["features_desired"][3:5]
    assert _relative_deviation(signals["image_point"], o_star) < 0.01
    camera = _camera_path(signals, h.models.true_X_PC)
    assert _relative_deviation(camera, camera[-1]) < 0.01


@pytest.fixture(scope="module")
def experiments():
    return {f"E{i}": _run(f"E{i}") for i in range(1, 7)}


def test_all_six_experiments_converge(experiments):
    for name, (signals, outcome, _) in experiments.items():
        assert outcome["status"] == "ok", name
        assert outcome["converged"], name
        e = signals["features"][-1] - signals["features_desired"]
        assert np.linalg.norm(e) < 0.01, name


def test_e4_tca_recovers_c1_c2_within_the_papers_time(experiments):
    signals, _, _ = experiments["E4"]
    t, tau = signals["t"], signals["tension_measured"]
    assert np.all(tau[0, [0, 1]] < 1.0)  # slack at the start
    for c in (0, 1):
        above = np.flatnonzero(tau[:, c] >= 1.0)
        assert 0.4 <= t[above[0]] <= 1.3, f"C{c + 1} at {t[above[0]]:.2f} s"


def test_without_tca_the_slack_stays_and_moves(experiments):
    """E3/E5: C1, C2 stay long for a while, cables go slack on the way and
    the pose estimate drifts more than with TCA (E4/E6)."""

    def pose_error(name):
        s, _, _ = experiments[name]
        return np.linalg.norm(s["p_WP"][-1] - s["p_WP_hat"][-1])

    for without, with_tca in (("E3", "E4"), ("E5", "E6")):
        s, _, _ = experiments[without]
        assert s["n_taut"].min() <= 5
        assert pose_error(without) > pose_error(with_tca)


def test_logged_signals_are_complete_and_finite(experiments):
    signals, _, _ = experiments["E4"]
    n = len(signals["t"])
    assert n == pytest.approx(10 * 25 + 1, abs=1)
    for key in RUN_SIGNALS:
        assert len(signals[key]) == n, key
        assert np.all(np.isfinite(signals[key])), key
    assert signals["features_desired"].shape == (6,)
    # TCA only ever shortens (eq. 11), and only E2/E4/E6 use it.
    assert np.all(signals["cable_velocity_tca"] <= 0.0)
    assert np.any(signals["cable_velocity_tca"] < 0.0)
    np.testing.assert_array_equal(experiments["E3"][0]["cable_velocity_tca"], 0.0)
