"""Nothing lost: Ctrl-C (SIGINT) or SIGTERM in the middle of `cdpr-drake run`
leaves a run directory whose meta.json says "interrupted" and whose signals
go up to that moment; meta.json is valid JSON whenever it exists, and no
temporary file is left behind (writes are a temporary file, then a rename)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cdpr_drake.common.files import write_json
from cdpr_drake.simulation.run_dir import read_run

SIGNALS = {"SIGINT": (signal.SIGINT, 130), "SIGTERM": (signal.SIGTERM, 143)}


def _default_signals():
    # A background shell starts its jobs with SIGINT ignored, and Python keeps
    # an ignored SIGINT ignored; a user's terminal does not.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out: Path):
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cdpr_drake",
            "run",
            "E4",
            "--no-record",
            "--duration",
            # Far more than the ~2 s of wall time before the signal can reach
            # at 25-30x real time.
            "600",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])},
    )


def _meta_if_any(out: Path):
    """meta.json parsed, or None if not there yet; a file that is there must
    always parse (it is only ever replaced whole)."""
    path = out / "meta.json"
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    return json.loads(text)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """Both runs at once; each is signalled once it has simulated ~2 s."""
    tmp = tmp_path_factory.mktemp("interrupt")
    runs = {name: (tmp / name, _start(tmp / name)) for name in SIGNALS}
    sent, ready = {}, {}
    deadline = time.monotonic() + 90
    polls = 0
    while len(sent) < len(runs) and time.monotonic() < deadline:
        for name, (out, process) in runs.items():
            if name in sent:
                continue
            meta = _meta_if_any(out)
            polls += meta is not None
            # "robot" is written just before the simulation starts.
            if meta is not None and "robot" in meta:
                ready.setdefault(name, time.monotonic())
                if time.monotonic() - ready[name] > 2.0:
                    process.send_signal(SIGNALS[name][0])
                    sent[name] = True
        time.sleep(0.05)
    results = {}
    for name, (out, process) in runs.items():
        stdout, stderr = process.communicate(timeout=60)
        results[name] = (out, process.returncode, stdout, stderr)
    assert polls > 0
    return results


@pytest.mark.parametrize("name", list(SIGNALS))
def test_an_interrupted_run_keeps_its_signals(interrupted, name):
    out, returncode, stdout, stderr = interrupted[name]
    assert returncode == SIGNALS[name][1], stderr
    assert "Traceback" not in stderr
    assert "interrupted" in stdout
    meta, signals = read_run(out)
    assert meta["status"] == "interrupted"
    assert meta["signal"] == name
    assert name in meta["failure"]
    t = signals["t"]
    # Simulated for a while (at least what was simulated before the signal),
    # nowhere near the 600 s asked for, and logged up to the interruption.
    assert 0.5 < meta["sim_time_s"] < 500.0
    assert t[0] == 0.0
    assert meta["sim_time_s"] - 0.04 - 1e-9 <= t[-1] <= meta["sim_time_s"] + 1e-9
    np.testing.assert_allclose(np.diff(t), 0.04, atol=1e-9)
    for key in ("p_WP", "tension_true", "cable_length", "features"):
        assert len(signals[key]) == len(t)
        assert np.all(np.isfinite(signals[key])), key
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    path = tmp_path / "meta.json"
    write_json(path, {"status": "running"})

    class Unserialisable:
        pass

    with pytest.raises(TypeError):
        write_json(path, {"status": Unserialisable()})
    assert json.loads(path.read_text()) == {"status": "running"}
    assert [p.name for p in tmp_path.iterdir()] == ["meta.json"]


@pytest.mark.parametrize("name", list(SIGNALS))
def test_an_interrupted_plant_demo_says_so_and_exits_like_run(tmp_path, name):
    """plant-demo ends an interrupt as `run` does: exit 130/143, meta.json
    "interrupted" with the signal, the signals logged so far kept."""
    out = tmp_path / "demo"
    process = subprocess.Popen(
        [sys.executable, "-m", "cdpr_drake", "plant-demo", "--no-record"]
        + ["--no-plot", "--duration", "100000", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])},
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        meta = _meta_if_any(out)
        if meta is not None and "robot" in meta:
            break
        time.sleep(0.05)
    time.sleep(1.0)
    process.send_signal(SIGNALS[name][0])
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == SIGNALS[name][1], stderr
    assert "Traceback" not in stderr
    meta, signals = read_run(out)
    assert meta["status"] == "interrupted"
    assert meta["signal"] == name
    assert name in meta["failure"]
    assert 0.0 < meta["sim_time_s"] < 100000.0
    assert len(signals["t"]) > 10
