"""The plant demo end to end: the run directory and its documented fields,
and the command line's handling of bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.simulation.plant_demo import run
from cdpr_drake.simulation.run_dir import read_run

SIGNALS = [
    "t",
    "cable_length",
    "tension_true",
    "tension_measured",
    "p_WP",
    "quat_WP",
    "v_WP",
    "w_WP",
]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "demo"
    run(PlantDemoConfig(duration_s=8.0, log_rate_hz=50.0), out)
    return read_run(out)


def test_run_directory_has_the_documented_fields(demo):
    meta, s = demo
    assert meta["status"] == "ok" and meta["failure"] is None
    for key in [
        "experiment",
        "scenario",
        "seed",
        "robot",
        "gravity",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "versions",
    ]:
        assert key in meta, key
    for key in [
        "exit_points_W",
        "anchor_points_P",
        "mass_kg",
        "com_P",
        "inertia_P_about_com",
        "cable_EA_N",
        "cable_damping_Ns_per_m",
    ]:
        assert key in meta["robot"], key
    assert meta["versions"]["drake"] and meta["versions"]["python"]
    assert meta["sim_time_s"] == pytest.approx(8.0)
    n = len(s["t"])
    assert n == pytest.approx(8.0 * 50 + 1, abs=1)
    for key in SIGNALS:
        assert key in s and len(s[key]) == n, key
    assert s["cable_length"].shape == (n, 8) and s["quat_WP"].shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(s["quat_WP"], axis=1), 1.0)
    assert all(np.all(np.isfinite(s[k])) for k in SIGNALS)


def test_profile_makes_cables_slack_and_taut_again(demo):
    _, s = demo
    t, tau = s["t"], s["tension_true"]
    assert np.all(tau[t < 0.5] > 1.0)  # pretensioned at the start
    slack = (t > 1.2) & (t < 2.0)
    np.testing.assert_array_equal(tau[slack][:, [0, 1]], 0.0)  # C1, C2 slack
    assert np.all(tau[(t > 3.5) & (t < 4.9)][:, [0, 1]] > 0.5)  # taut again
    assert np.all(tau[t > 7.5] > 1.0)
    # The measured tensions follow the true ones within the sensor's errors.
    err = s["tension_measured"] - tau
    assert np.median(np.abs(err)) < 1.5


def test_velocity_matches_position_derivative(demo):
    _, s = demo
    v_fd = np.gradient(s["p_WP"], s["t"], axis=0)
    assert np.max(np.abs(v_fd - s["v_WP"])[5:-5]) < 0.02


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "cdpr_drake", *args], capture_output=True, text=True
    )


def test_cli_plant_demo_writes_a_run(tmp_path):
    out = tmp_path / "cli"
    r = _cli("plant-demo", "--out", str(out), "--duration", "0.5", "--no-plot")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "meta.json").read_text())["status"] == "ok"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--duration", "-1"], "--duration"),
        (["--robot", "nope"], "robot"),
        (["--robot", "/no/such/file.yaml"], "cannot read"),
        (["--set", "initial_pose.xyz=[0, 0, 2]"], "initial_pose: the cables of"),
        (["--set", "initial_pose.xyz=[0, 0]"], "initial_pose: expected xyz"),
        (["--set", "profile.first_cables=[9]"], "profile.first_cables"),
        (["--set", "nope=1"], "nope: unknown key"),
    ],
)
def test_cli_bad_input_is_one_line_and_status_2(tmp_path, args, needle):
    r = _cli("plant-demo", "--out", str(tmp_path / "x"), "--no-plot", *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()  # refused before the run directory


def test_cli_starts_where_the_robot_file_or_set_says(tmp_path):
    """CoGiRo starts at its own initial_pose (not ACROBOT's); --set
    initial_pose.xyz moves the start and keeps the robot's orientation."""
    out = tmp_path / "cogiro"
    r = _cli(
        "plant-demo",
        "--robot",
        "cogiro",
        "--duration",
        "0.2",
        "--no-plot",
        "--no-record",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    start = json.loads((out / "meta.json").read_text())["start"]
    assert start["method"] == "maxmin"
    np.testing.assert_allclose(start["pose"]["xyz"], [1.0, 0.6, 1.8])
    out = tmp_path / "moved"
    r = _cli(
        "plant-demo",
        "--set",
        "initial_pose.xyz=[0.0, 0.0, 0.4]",
        "--duration",
        "0.2",
        "--no-plot",
        "--no-record",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    start = json.loads((out / "meta.json").read_text())["start"]
    np.testing.assert_allclose(start["pose"]["xyz"], [0.0, 0.0, 0.4])
    np.testing.assert_allclose(start["pose"]["rxyz_deg"], [-18, 10, 4], atol=1e-9)
