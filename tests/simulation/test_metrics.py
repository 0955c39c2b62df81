"""cdpr_drake.simulation.metrics: known answers on synthetic signals, the
models rebuilt from meta.json, and the criterion recomputed from the logs of
a real short run against the online StabilityMonitor."""

import json

import numpy as np
import pytest

from cdpr_drake.simulation.metrics import (
    METRIC_FIELDS,
    METRICS_FILE,
    camera_mounts,
    compute_metrics,
    convergence,
    intervals,
    metrics_from_signals,
    pose_errors,
    poses,
    recovery_time,
    robot_from_meta,
    segment_distance,
    stability_from_logs,
    taut_count,
    write_metrics,
)
from cdpr_drake.systems.stability import StabilityMonitor

T = 0.04


def test_recovery_time_is_when_tension_stays_above_threshold():
    t = np.arange(10) * T
    tau = np.array([0.2, 0.3, 1.5, 0.8, 1.2, 2.0, 3.0, 3.0, 3.0, 3.0])
    # It first reaches 1 N at index 2, dips at 3, and stays from index 4.
    assert recovery_time(t, tau, 1.0) == pytest.approx(4 * T)
    assert recovery_time(t, np.full(10, 2.0), 1.0) == 0.0
    assert recovery_time(t, np.append(np.full(9, 2.0), 0.5), 1.0) is None
    # A NaN reading is not taut.
    assert recovery_time(t, np.append(np.full(9, 2.0), np.nan), 1.0) is None


def test_intervals_of_a_known_boolean():
    t = np.arange(8) * 0.5
    mask = [False, True, True, False, False, True, False, True]
    # Samples are held: a run i..j is [t_i, t_{j+1}), the last one lasts a period.
    assert intervals(t, mask) == [[0.5, 1.5], [2.5, 3.0], [3.5, 4.0]]
    assert intervals(t, np.zeros(8, bool)) == []
    assert intervals(t, np.ones(8, bool)) == [[0.0, 4.0]]


def test_deviation_of_a_bent_path():
    a, b = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    # A triangle bent 0.3 sideways in the middle, and a point past the end.
    path = np.array([[0.0, 0.0], [0.25, 0.15], [0.5, 0.3], [0.75, 0.15], [1.0, 0.0]])
    np.testing.assert_allclose(segment_distance(path, a, b), [0, 0.15, 0.3, 0.15, 0])
    assert segment_distance([[1.3, 0.4]], a, b)[0] == pytest.approx(0.5)
    assert segment_distance([[0.2, 0.1]], a, a)[0] == pytest.approx(np.hypot(0.2, 0.1))


def test_pose_errors_of_a_known_offset():
    q_id = [1.0, 0.0, 0.0, 0.0]
    angle = np.radians(5.0)
    q = [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]
    err_m, err_deg = pose_errors([0, 0, 0.3], q_id, [0.03, 0.04, 0.3], q)
    assert err_m == pytest.approx(0.05)
    assert err_deg == pytest.approx(5.0)


def test_convergence_needs_the_hold_and_the_end():
    t = np.arange(100) * 0.1
    e = np.where(t < 6.0, 1.0, 0.001)
    assert convergence(t, e, np.ones(100), 0.01, 0.5) == (True, pytest.approx(6.0))
    assert convergence(t, e, np.ones(100), 0.01, 5.0) == (False, None)
    e[-1] = 1.0  # leaves the tolerance at the end
    assert convergence(t, e, np.ones(100), 0.01, 0.5) == (False, None)


def _synthetic_run():
    """A meta/signals pair with known answers: C1, C2 slack at the start, C1
    recovers at 0.4 s, C2 never; 4 cables slack at 0.2 s; an image path bent
    0.1 sideways at its middle; Π lost on [0.2, 0.32)."""
    n, m = 25, 8
    t = np.arange(n) * T
    tau = np.full((n, m), 5.0)
    tau[:, 0] = np.where(t < 0.4 - 1e-9, 0.1, 3.0)
    tau[:, 1] = 0.2
    tau[5, 4:6] = 0.0  # 4 slack at t = 0.2
    o0, o_star = np.array([0.4, -0.2]), np.array([-0.4, 0.3])
    u = np.linspace(0.0, 1.0, n)
    normal = np.array([0.5, 0.8]) / np.linalg.norm([0.5, 0.8])
    image = (
        o0 + u[:, None] * (o_star - o0) + (0.1 * np.sin(np.pi * u))[:, None] * normal
    )
    s_star = np.array([0, 0, 0, *o_star, 0])
    features = np.tile(s_star, (n, 1))
    features[:10, 3:5] = image[:10]  # at s* from 0.4 s on
    meta = {"scenario": {"tca": {"tau_threshold_N": 1.0}, "end": {}}}
    signals = {
        "t": t,
        "tension_measured": tau,
        "p_WP": np.zeros((n, 3)),
        "quat_WP": np.tile([1.0, 0, 0, 0], (n, 1)),
        "p_WP_hat": np.tile([0.0, 0.02, 0.0], (n, 1)),
        "quat_WP_hat": np.tile([1.0, 0, 0, 0], (n, 1)),
        "image_point": image,
        "target_visible": np.ones(n, bool),
        "features": features,
        "features_desired": s_star,
    }
    min_eig = np.where((t >= 0.2 - 1e-9) & (t < 0.32), -1.0, 0.5)
    return meta, signals, (min_eig, taut_count(tau, 1.0))


def test_metrics_of_a_synthetic_run():
    meta, signals, stability = _synthetic_run()
    m = metrics_from_signals(meta, signals, stability)
    assert set(m) == METRIC_FIELDS
    assert m["slack_recovery_time_s"] == {"C1": pytest.approx(0.4), "C2": None}
    assert m["final_pose_error_m"] == pytest.approx(0.02)
    assert m["final_pose_error_deg"] == pytest.approx(0.0, abs=1e-6)
    assert m["image_path_max_deviation"] == pytest.approx(0.1, rel=1e-9)
    assert m["final_feature_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["min_taut_cables"] == 4
    assert m["max_slack_cables"] == 4
    assert m["unstable_intervals"] == [[0.2, 0.32]]
    assert m["stable_fraction"] == pytest.approx(1.0 - 0.12 / (25 * T))
    assert m["converged"] is True
    assert m["time_to_converge_s"] == pytest.approx(0.4)


def test_stability_from_logs_is_the_online_monitor(short_e4_run):
    meta, s = short_e4_run.meta, short_e4_run.signals
    min_eig, n_taut = stability_from_logs(meta, s)
    # The run logs the same criterion, computed after the run.
    np.testing.assert_allclose(min_eig, s["stability_min_eig"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(n_taut, s["n_taut"])
    # And the online monitor itself, sample by sample.
    monitor = StabilityMonitor(short_e4_run.models, short_e4_run.scenario)
    X_WP = poses(s["p_WP"], s["quat_WP"])
    X_WP_hat = poses(s["p_WP_hat"], s["quat_WP_hat"])
    for k in range(len(X_WP)):
        ref = monitor.criterion(
            X_WP[k],
            X_WP_hat[k],
            s["features"][k],
            float(s["depth"][k]),
            s["theta_u_CdC"][k],
            s["tension_measured"][k],
        )
        assert min_eig[k] == pytest.approx(ref[0], abs=1e-9) and n_taut[k] == ref[1]
    # The run is not trivial: slack cables and both signs of λ_min.
    assert n_taut.min() < 8
    assert (min_eig > 0).any() and (min_eig <= 0).any()
    old = {k: v for k, v in s.items() if k not in ("depth", "theta_u_CdC")}
    with pytest.raises(ValueError, match="depth, theta_u_CdC not logged"):
        stability_from_logs(meta, old)


def test_models_rebuilt_from_meta_match_the_scenario(short_e4_run):
    models = short_e4_run.models
    nominal_X_PC, true_X_PC = camera_mounts(short_e4_run.meta)
    np.testing.assert_allclose(
        true_X_PC.GetAsMatrix4(), models.true_X_PC.GetAsMatrix4(), atol=1e-12
    )
    np.testing.assert_allclose(
        nominal_X_PC.GetAsMatrix4(), models.nominal_X_PC.GetAsMatrix4(), atol=1e-12
    )
    for key, ref in (
        ("robot", models.true_robot),
        ("nominal_robot", models.nominal_robot),
    ):
        robot = robot_from_meta(short_e4_run.meta[key])
        np.testing.assert_allclose(robot.p_WA, ref.p_WA)
        np.testing.assert_allclose(robot.p_PB, ref.p_PB)


def test_write_metrics(short_e4_run, tmp_path):
    # A copy of the run directory: the shared one stays as the run left it.
    for name in ("meta.json", "signals.npz"):
        (tmp_path / name).write_bytes((short_e4_run.path / name).read_bytes())
    path = write_metrics(tmp_path)
    assert path == tmp_path / METRICS_FILE
    m = json.loads(path.read_text())
    assert set(m) == METRIC_FIELDS
    assert set(m["slack_recovery_time_s"]) == {"C1", "C2"}
    assert m == json.loads(json.dumps(compute_metrics(tmp_path)))
    stability = stability_from_logs(short_e4_run.meta, short_e4_run.signals)
    assert m == json.loads(json.dumps(compute_metrics(tmp_path, stability)))
