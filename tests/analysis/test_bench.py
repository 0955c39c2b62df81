"""The benchmark's pieces measure what they say (not how fast: speed targets
live in `make bench`, never in timed tests)."""

import numpy as np

from analysis.bench import TARGETS, camera_frame_costs, floor, verdict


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


def test_verdicts_follow_the_targets():
    assert "camera_frame_ms" in TARGETS
    assert "met" in verdict("camera_frame_ms", 1.0).lower()
    assert "not met" in verdict("camera_frame_ms", 100.0).lower()
