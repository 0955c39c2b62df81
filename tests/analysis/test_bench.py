"""The benchmark's pieces measure what they say (not how fast: speed targets
live in `make bench`, never in timed tests)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis import bench
from analysis.bench import (
    TARGETS,
    against,
    camera_frame_costs,
    closed_loop_peer_run,
    floor,
    logging_cost,
    loop_profile,
    sweep_scaling,
    trajectory_error,
    verdict,
)
from cdpr_drake.assembly.closed_loop import FIG4_BLOCKS
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import simulate


def test_camera_frame_costs_render_and_find_the_tag():
    c = camera_frame_costs(frames=3)
    assert c["frames_with_pose"] == 3  # every rendered frame gave a pose
    assert c["renderer"] in ("RenderEngineGl", "RenderEngineVtk")
    assert c["render_ms"] > 0 and c["detect_pnp_ms"] > 0
    assert np.isclose(c["camera_frame_ms"], c["render_ms"] + c["detect_pnp_ms"])


def test_floor_compares_the_plant_with_an_empty_system():
    f = floor(repeat=1)
    assert f["plant_in_simulator_us"] > f["empty_in_simulator_us"] > 0
    assert np.isclose(
        f["floor_ratio"], f["plant_in_simulator_us"] / f["empty_in_simulator_us"]
    )


def test_logging_cost_logs_at_both_rates_with_the_same_steps():
    c = logging_cost(duration=0.4, repeat=1)
    assert c["base"]["samples"] == 11 and c["fine"]["samples"] == 201
    # The log at 500 Hz adds no event: the integrator does the same work.
    assert c["fine"]["derivative_evaluations"] == c["base"]["derivative_evaluations"]
    assert np.isclose(
        c["logging_500hz_ratio"], c["fine"]["loop_s"] / c["base"]["loop_s"]
    )


def test_sweep_scaling_times_the_sample_phase_on_1_and_2_workers():
    from analysis.sweep import GridAxis, SweepSpec

    spec = SweepSpec(
        name="tiny",
        overrides=["duration_s=0.2"],
        grid=[GridAxis(key="slack_m", values=[0.02, 0.04, 0.06])],
    )
    r = sweep_scaling(spec)
    for workers in (1, 2):
        w = r[f"workers_{workers}"]
        assert w["samples"] == w["ok"] == 3
        assert 0 < w["fixed_cost_s"] < w["fixed_cost_s"] + w["sample_phase_s"]
        assert w["fixed_cost_s"] + w["sample_phase_s"] <= w["whole_s"]
    assert np.isclose(
        r["sweep_scaling"],
        r["workers_2"]["samples_per_min"] / r["workers_1"]["samples_per_min"],
    )


def test_verdicts_follow_the_targets():
    assert "camera_frame_ms" in TARGETS
    assert "met" in verdict("camera_frame_ms", 1.0).lower()
    assert "not met" in verdict("camera_frame_ms", 100.0).lower()


def test_closed_loop_peer_follows_the_diagram():
    pytest.importorskip("mujoco")
    overrides = ["camera.mode=geometric", "record=false", "duration_s=0.2"]
    signals, outcome, _ = simulate(load_scenario("E4", overrides))
    _, _, poses = closed_loop_peer_run(load_scenario("E4", overrides))
    ours = np.column_stack([signals["p_WP"], signals["quat_WP"]])
    assert poses.shape == ours.shape == (6, 7)
    np.testing.assert_array_equal(poses[0, 0:3], ours[0, 0:3])  # the same start
    dp, dtheta = trajectory_error(ours, poses)
    assert 0.0 < dp < 0.5e-3 and dtheta < 0.2  # two plants, two integrators


def test_loop_profile_times_each_block():
    r = loop_profile(duration=0.2)
    blocks = r["blocks"]
    assert set(FIG4_BLOCKS) - {"Camera", "FeatureExtraction"} <= set(blocks)
    # The servo law updates latency after each of the 5 frames of 0.2 s.
    assert blocks["VisualServoLaw"]["calls"] == 5
    assert blocks["CablePlant"]["calls"] >= r["derivative_evaluations"]
    assert all(b["s"] > 0 for b in blocks.values()) and r["drake_s"] > 0


def test_against_refuses_a_folder_without_a_checkout(tmp_path):
    with pytest.raises(ConfigError, match="--against: expected a checkout"):
        against(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "cdpr_drake", "bench", "--against", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0  # one line, no traceback
    assert "--against" in done.stderr


def test_against_times_both_checkouts_alternately(monkeypatch, tmp_path):
    # Another "checkout": this one's Python under another folder's .venv.
    venv = tmp_path / ".venv" / "bin"
    venv.mkdir(parents=True)
    (venv / "python").symlink_to(sys.executable)
    (venv / "cdpr-drake").symlink_to(sys.executable)
    calls = []

    def measure(figure, before, now):
        # Times in turn: a slow phase (the first pair), then a fast one.
        before, now = iter(before), iter(now)

        def fake(python, root):
            calls.append((figure, root == tmp_path.resolve()))
            return next(before) if root == tmp_path.resolve() else next(now)

        return fake

    monkeypatch.setattr(bench, "_e4_loop_in", measure("e4", [0.6, 0.3], [0.4, 0.25]))
    monkeypatch.setattr(bench, "_tracking_lap_in", measure("lap", [0.9] * 2, [0.6] * 2))
    out = against(tmp_path, repeat=2)
    # The pairs' ratios 1.5 and 1.2; the best times 0.3 against 0.25.
    assert out["e4_loop"]["ratio"] == pytest.approx(1.35)
    assert out["e4_loop"]["best_ratio"] == pytest.approx(1.2)
    assert out["e4_loop_vs_before"] == pytest.approx(1.35)
    assert out["tracking_lap_vs_before"] == pytest.approx(1.5)
    assert (
        calls == [("e4", True), ("e4", False)] * 2 + [("lap", True), ("lap", False)] * 2
    )
    assert verdict("e4_loop_vs_before", out["e4_loop_vs_before"]).startswith("NOT")
    assert verdict("e4_loop_vs_before", 1.5).startswith("met")
    assert "NOT met" in verdict("tracking_lap_vs_before", out["tracking_lap_vs_before"])


def test_e4_loop_script_measures_this_checkout():
    # The script `against` runs in the other checkout's Python, here in this
    # one's: it finds e4_loop in either layout and prints the loop's time.
    t = bench._e4_loop_in(Path(sys.executable), Path(bench.__file__).parents[1])
    assert 0.0 < t < 60.0
