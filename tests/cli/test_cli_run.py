"""`cdpr-drake run` and `cdpr-drake diagram` through the real command line."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from cdpr_drake.assembly.closed_loop import FIG4_BLOCKS
from cdpr_drake.simulation.run_dir import RUN_SIGNALS, read_run


def _cli(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "cdpr_drake", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_run_writes_the_documented_run_directory(tmp_path):
    out = tmp_path / "E4"
    r = _cli(
        "run",
        "E4",
        "--out",
        str(out),
        "--duration",
        "2",
        "--no-record",
        "--log-rate",
        "50",
    )
    assert r.returncode == 0, r.stderr
    meta, s = read_run(out)
    assert meta["experiment"] == "E4" and meta["status"] == "ok"
    assert meta["scenario"]["slack_m"] == 0.04
    assert meta["scenario"]["duration_s"] == 2.0
    assert meta["robot"]["exit_points_W"] != meta["nominal_robot"]["exit_points_W"]
    for key in [
        "seed",
        "gravity",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "versions",
        "failure",
    ]:
        assert key in meta, key
    n = len(s["t"])
    assert n == 101
    for key in RUN_SIGNALS:
        assert s[key].shape[0] == n, key
    assert s["features_desired"].shape == (6,)
    assert s["target_visible"].dtype == bool


def test_run_flags_reach_the_scenario(tmp_path):
    out = tmp_path / "run"
    r = _cli(
        "run",
        "E3",
        "--out",
        str(out),
        "--duration",
        "0.5",
        "--no-record",
        "--ideal",
        "--tca",
        "--set",
        "tca.k_c=0.02",
        "--set",
        "seed=3",
    )
    assert r.returncode == 0, r.stderr
    meta = json.loads((out / "meta.json").read_text())
    sc = meta["scenario"]
    assert sc["ideal"] and sc["tca"]["enabled"] and sc["tca"]["k_c"] == 0.02
    assert meta["seed"] == 3
    np.testing.assert_allclose(
        meta["robot"]["exit_points_W"], meta["nominal_robot"]["exit_points_W"]
    )


@pytest.mark.parametrize(
    "args, needle",
    [
        (["E9"], "experiment"),
        (["E4", "--set", "tca.kc=1"], "tca.kc"),
        (["E4", "--set", "lambda_gain=-1"], "lambda_gain"),
        (["E4", "--duration", "0"], "--duration"),
        (["E4", "--camera", "fisheye"], "--camera"),
        (["--scenario-file", "/no/such.yaml"], "cannot read"),
    ],
)
def test_run_bad_input_is_one_line_and_status_2(tmp_path, args, needle):
    r = _cli("run", *args, "--out", str(tmp_path / "x"), "--no-record")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_diagram_names_the_blocks_of_fig4(tmp_path):
    out = tmp_path / "fig4.dot"
    r = _cli("diagram", "--out", str(out))
    assert r.returncode == 0, r.stderr
    dot = out.read_text()
    for name in FIG4_BLOCKS:
        assert name in dot, name
    if shutil.which("dot"):
        svg = tmp_path / "fig4.svg"
        r = _cli("diagram", "--out", str(svg))
        assert r.returncode == 0, r.stderr
        assert "<svg" in svg.read_text()


def test_run_leaves_a_replay_and_readable_files(tmp_path):
    out = tmp_path / "rec"
    r = _cli("run", "E2", "--out", str(out), "--duration", "1")
    assert r.returncode == 0, r.stderr
    html = (out / "recording.html").read_text()
    assert len(html) > 100_000 and "<script" in html
    meta = json.loads((out / "meta.json").read_text())
    assert np.asarray(meta["true_X_PC"]).shape == (4, 4)
    for name in ("meta.json", "signals.npz", "recording.html"):
        assert (out / name).stat().st_mode & 0o044 == 0o044, name  # group/other read
