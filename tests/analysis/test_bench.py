"""The benchmark's pieces measure what they say (not how fast: speed targets
live in `make bench`, never in timed tests)."""

import numpy as np
import pytest

from analysis.bench import (
    TARGETS,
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
