"""Tracking a mobile robot: the track and the lap counter, the
two-tag camera alone, the known-tag correction, short tracking runs and
their failure reasons."""

import json
import math
import os
import signal
import threading

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.model.tracking import (
    LapCounter,
    Track,
    TrackConfig,
    follow_pose,
    load_tracking_scenario,
    path_tensions,
)
from cdpr_drake.simulation.tracking import run_tracking, simulate_tracking
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.streamlog import chunk_paths, read_chunks
from cdpr_drake.systems.tracking import KnownTagCorrection, TwoTagCamera

# A short track (about 5.4 s a lap) for the closed-loop tests, with the
# known tag in view over part of the lap.
SHORT = [
    "track.semi_axes_m=[0.05, 0.04]",
    "fixed_tag.X_WT.xyz=[0.08, 0.1172, 0.0]",
]


# --- the track and the lap counter -------------------------------------------


def test_ellipse_perimeter_start_and_constant_speed():
    a, b = 0.15, 0.10
    track = Track(TrackConfig(center_xy=[0.1, -0.2], semi_axes_m=[a, b], height_m=0.05))
    h = ((a - b) / (a + b)) ** 2  # Ramanujan's second approximation
    ramanujan = math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))
    assert track.perimeter == pytest.approx(ramanujan, rel=1e-6)
    np.testing.assert_allclose(track.point(0.0), [0.25, -0.2, 0.05], atol=1e-12)
    np.testing.assert_allclose(track.point(0.25)[:2], [0.1, -0.1], atol=1e-6)
    # Constant speed: equal time steps cover equal arc lengths.
    t = np.linspace(0.0, track.lap_period, 201)
    p = np.array([track.X_WT(ti).translation() for ti in t])
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    np.testing.assert_allclose(steps, track.perimeter / 200, rtol=1e-3)
    np.testing.assert_allclose(p[-1], p[0], atol=1e-9)  # closed


def test_rounded_rectangle_perimeter():
    a, b, r = 0.15, 0.10, 0.04
    track = Track(
        TrackConfig(shape="rounded_rectangle", semi_axes_m=[a, b], corner_radius_m=r)
    )
    exact = 4 * (a - r) + 4 * (b - r) + 2 * math.pi * r
    assert track.perimeter == pytest.approx(exact, rel=1e-4)


def test_lap_counter():
    counter = LapCounter(start_phase=0.25)
    assert [counter.update(p) for p in (0.25, 0.6, 0.999, 1.0, 1.5)] == [0, 0, 0, 1, 0]
    assert counter.update(3.1) == 2  # a jump over two ends
    assert counter.laps == 3


def test_default_track_keeps_the_cables_able_to_hold_the_platform():
    scenario = load_tracking_scenario("tracking")
    mins = path_tensions(scenario, load_robot(scenario.robot))
    assert None not in mins
    assert min(mins) >= scenario.tca.tau_threshold_N  # τ ≥ τ_t all along


# --- the camera and the correction, alone --------------------------------------


def _hand_projection(X_WP, X_PC, X_WT, K, size):
    p_CQ = ((X_WP @ X_PC).inverse() @ X_WT).multiply(tag_corners_T(size).T).T
    return (
        p_CQ[:, :2] / p_CQ[:, 2:3] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    ).ravel()


def _camera_scene():
    config = CameraConfig(period_s=0.04)
    X_PC = config.X_PC_transform()
    X_WP = RigidTransform(RollPitchYaw(0.02, -0.03, 0.1), [0.01, 0.02, 0.40])
    X_WT = RigidTransform(RollPitchYaw(0, 0, 0.05), [-0.10, 0.10, 0.05])
    X_WT2 = RigidTransform([0.0, 0.12, 0.0])
    return config, X_PC, X_WP, X_WT, X_WT2


def test_two_tag_camera_alone_matches_a_hand_projection():
    config, X_PC, X_WP, X_WT, X_WT2 = _camera_scene()
    camera = TwoTagCamera(config, X_WT2)
    context = camera.CreateDefaultContext()
    camera.X_WP_input.FixValue(context, X_WP)
    camera.X_WT_input.FixValue(context, X_WT)
    simulator = Simulator(camera, context)
    simulator.Initialize()  # the first frame, at initialisation
    K, size = config.K(), config.tag_size_m
    assert camera.visible_output.Eval(context)[0] == 1.0
    assert camera.fixed_visible_output.Eval(context)[0] == 1.0
    np.testing.assert_allclose(
        camera.corners_output.Eval(context),
        _hand_projection(X_WP, X_PC, X_WT, K, size),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        camera.fixed_corners_output.Eval(context),
        _hand_projection(X_WP, X_PC, X_WT2, K, size),
        atol=1e-9,
    )
    # Far from the fixed tag, only the robot's tag is seen.
    far = TwoTagCamera(config, RigidTransform([1.0, 0.12, 0.0]))
    c2 = far.CreateDefaultContext()
    far.X_WP_input.FixValue(c2, X_WP)
    far.X_WT_input.FixValue(c2, X_WT)
    Simulator(far, c2).Initialize()
    assert far.visible_output.Eval(c2)[0] == 1.0
    assert far.fixed_visible_output.Eval(c2)[0] == 0.0


def test_known_tag_correction_is_exact_with_an_ideal_model():
    """Camera → FeatureExtraction (tag id 1, solvePnP) → correction: the
    corrected pose is the true one when the mount is known exactly."""
    config, X_PC, X_WP, X_WT, X_WT2 = _camera_scene()
    builder = DiagramBuilder()
    camera = builder.AddSystem(TwoTagCamera(config, X_WT2))
    fixed_config = CameraConfig(period_s=0.04, tag_id=1)
    extraction = builder.AddSystem(FeatureExtraction(fixed_config, source="corners"))
    correction = builder.AddSystem(KnownTagCorrection(X_WT2, X_PC))
    builder.Connect(camera.fixed_corners_output, extraction.corners_input)
    builder.Connect(camera.fixed_visible_output, extraction.corners_visible_input)
    builder.Connect(extraction.X_CT_output, correction.X_CT2_input)
    builder.Connect(extraction.visible_output, correction.visible_input)
    builder.ExportInput(camera.X_WP_input, "X_WP")
    builder.ExportInput(camera.X_WT_input, "X_WT")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, X_WP)
    diagram.get_input_port(1).FixValue(context, X_WT)
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.05)  # a frame, then its extraction
    cc = correction.GetMyContextFromRoot(context)
    assert correction.correction_valid_output.Eval(cc)[0] == 1.0
    X = correction.X_WP_correction_output.Eval(cc)
    np.testing.assert_allclose(X.translation(), X_WP.translation(), atol=1e-8)
    np.testing.assert_allclose(
        X.rotation().matrix(), X_WP.rotation().matrix(), atol=1e-8
    )
    # The formula on its own.
    X_CT2 = (X_WP @ X_PC).inverse() @ X_WT2
    assert correction.correction(X_CT2).IsNearlyEqualTo(X_WP, 1e-12)
    assert follow_pose(X_WT2, X_CT2, X_PC).IsNearlyEqualTo(X_WP, 1e-12)


# --- short runs ---------------------------------------------------------------------


def test_short_run_counts_laps_and_writes_its_files(tmp_path):
    scenario = load_tracking_scenario("tracking", [*SHORT, "laps=2"])
    metrics = run_tracking(scenario, tmp_path)
    assert metrics["status"] == "ok", metrics["failure_reason"]
    assert metrics["laps_completed"] == 2 and metrics["failure_lap"] is None
    assert metrics["sim_time_s"] == pytest.approx(2 * metrics["lap_period_s"], abs=0.1)
    laps = json.loads((tmp_path / "laps.json").read_text())["laps"]
    assert [lap["lap"] for lap in laps] == [0, 1]
    assert all(lap["complete"] and lap["corrections"] > 0 for lap in laps)
    assert json.loads((tmp_path / "metrics.json").read_text())["laps_completed"] == 2
    assert json.loads((tmp_path / "meta.json").read_text())["status"] == "ok"
    data = read_chunks(tmp_path / "signals")
    # 5 Hz from t = 0.
    assert len(data["t"]) == int(metrics["sim_time_s"] * 5) + 1
    np.testing.assert_allclose(np.diff(data["t"]), 0.2, atol=1e-9)
    assert data["state"].shape[1] == 13 and data["tension_true"].shape[1] == 8
    assert data["fixed_tag_visible"].any() and data["target_visible"].all()


def test_cogiro_tracks_a_lap_with_its_tags_in_view(tmp_path):
    """The built-in CoGiRo tracking scenario (CASPR's CoGiRo, the track
    scaled by 10): a lap ends ok, the robot's tag in view all along and the
    fixed tag seen over part of it."""
    scenario = load_tracking_scenario("tracking_cogiro", ["laps=1"])
    assert scenario.robot == "cogiro_caspr"
    metrics = run_tracking(scenario, tmp_path)
    assert metrics["status"] == "ok", metrics["failure_reason"]
    assert metrics["laps_completed"] == 1
    data = read_chunks(tmp_path / "signals")
    assert data["target_visible"].all() and data["fixed_tag_visible"].any()


def test_the_known_tag_removes_an_estimation_error():
    """Ideal model, the estimator started 3 cm off: the known tag, in view
    from the start, resets the estimate to the truth; without it the dead
    reckoning keeps the offset."""
    base = [*SHORT, "laps=1", "ideal=true", "initial_estimate_error_m=[0.03, 0, 0]"]
    with_tag, _ = simulate_tracking(load_tracking_scenario("tracking", base))
    without, _ = simulate_tracking(
        load_tracking_scenario("tracking", [*base, "fixed_tag.enabled=false"])
    )
    assert with_tag["status"] == without["status"] == "ok"
    assert without["pose_error_mean_m"] > 0.025
    # What is left is the lag of the winches behind the commanded twist that
    # the estimator integrates (about speed × 0.1 s).
    assert with_tag["pose_error_mean_m"] < 0.008


@pytest.mark.parametrize(
    "overrides, reason",
    [
        (
            # A robot too fast on a track too large for the camera's view.
            ["track.semi_axes_m=[0.3, 0.25]", "track.speed_m_per_s=0.6"],
            "target out of view",
        ),
        (["tension_limit_N=5"], "tension limit"),
        (
            ["slack_cables=[1, 2, 5, 6]", "slack_m=0.05", "tca.enabled=false"],
            "stability lost",
        ),
    ],
)
def test_failure_reasons(overrides, reason):
    scenario = load_tracking_scenario("tracking", [*SHORT, "laps=2", *overrides])
    metrics, _ = simulate_tracking(scenario)
    assert metrics["status"] == "failed"
    assert metrics["failure_reason"].startswith(reason), metrics["failure_reason"]
    assert metrics["failure_lap"] == metrics["laps_completed"] + 1


def test_interrupted_run_keeps_meta_laps_and_chunks(tmp_path):
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals need the main thread")
    scenario = load_tracking_scenario("tracking", [*SHORT, "laps=50", "chunk_rows=5"])
    timer = threading.Timer(4.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        metrics = run_tracking(scenario, tmp_path)
    finally:
        timer.cancel()
    assert metrics["status"] == "interrupted"
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "interrupted"
    assert (tmp_path / "laps.json").exists() and (tmp_path / "metrics.json").exists()
    assert len(chunk_paths(tmp_path / "signals")) >= 1
    data = read_chunks(tmp_path / "signals")
    assert data["t"][-1] == pytest.approx(metrics["sim_time_s"], abs=0.2)


def test_bad_tracking_input():
    with pytest.raises(ConfigError, match="track.shape"):
        load_tracking_scenario("tracking", ["track.shape=square"])
    with pytest.raises(ConfigError, match="fixed_tag.tag_id"):
        load_tracking_scenario("tracking", ["fixed_tag.tag_id=0"])
    with pytest.raises(ConfigError, match="camera.mode"):
        load_tracking_scenario("tracking", ["camera.mode=rendered"])


def test_cli_tracking_writes_metrics_and_the_per_lap_figure(tmp_path, capsys):
    from cdpr_drake.cli import main

    argv = ["tracking", "--laps", "1", "--no-tca", "--out", str(tmp_path)]
    for item in SHORT:
        argv += ["--set", item]
    assert main(argv) == 0
    assert "tracking: ok, 1 laps" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["laps_completed"] == 1 and metrics["tca_enabled"] is False
    assert (tmp_path / "laps.png").stat().st_size > 10_000
    assert main(["tracking", "--laps", "0"]) == 2
