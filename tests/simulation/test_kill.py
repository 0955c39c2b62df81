"""Nothing lost on a crash: SIGKILL (what the out-of-memory killer or a power
cut does) in the middle of `cdpr-drake run` and `cdpr-drake tracking`
leaves the chunks written so far; `show` reports the run killed, and the
kept signals are bit for bit those of an uninterrupted run up to where
they stop. And SIGTERM or SIGINT stops a run at once whatever its pacing.

The killed runs are paced at real time (simulator.target_realtime_rate),
which changes no value (the harness paces between integrator steps), so
that they are still running when the test kills them; the uninterrupted
runs they are compared with are not paced. The test waits for chunks on
disk before it kills, so it does not depend on the machine's speed."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cdpr_drake.cli import main
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.tracking import load_tracking_scenario
from cdpr_drake.simulation.closed_loop import simulate
from cdpr_drake.simulation.run_dir import read_run
from cdpr_drake.simulation.tracking import simulate_tracking
from cdpr_drake.systems.streamlog import read_chunks

ROOT = Path(__file__).parents[2]
PACED = ["--set", "simulator.target_realtime_rate=1.0"]
# Far longer than the wall time the test waits for its chunks.
DURATION = 30.0
COMMANDS = {
    "run": ["run", "E4", "--no-record", "--duration", f"{DURATION}"],
    "tracking": ["tracking", "--no-plot", "--duration", f"{DURATION}"],
}


def _default_signals():
    # A background shell starts its jobs with SIGINT ignored; a terminal not.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "cdpr_drake", *args, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _wait_for(path: Path, process: subprocess.Popen, timeout=120.0) -> None:
    """Polls until `path` exists (the process still running)."""
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"no {path.name} after {timeout} s"
        time.sleep(0.05)


def _show(out: Path, capsys) -> dict:
    capsys.readouterr()
    assert main(["show", str(out), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _assert_prefix(kept: dict, whole: dict, per_run=()):
    """Every field of `kept` is `whole`'s, cut to kept's samples."""
    assert set(kept) == set(whole)
    n = len(kept["t"])
    assert 0 < n < len(whole["t"])
    for k, v in whole.items():
        expected = v if k in per_run else v[:n]
        assert kept[k].dtype == expected.dtype, k
        np.testing.assert_array_equal(kept[k], expected, err_msg=k)


@pytest.mark.parametrize("command", list(COMMANDS))
def test_sigkill_keeps_the_chunks_and_show_says_killed(tmp_path, capsys, command):
    out = tmp_path / command
    process = _start([*COMMANDS[command], *PACED], out)
    try:
        _wait_for(out / "signals" / "chunk_00001.npz", process)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGKILL
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "running" and meta["pid"] == process.pid
    shown = _show(out, capsys)
    assert shown["status"] == "killed" and str(process.pid) in shown["failure"]
    assert shown["samples"] >= 2 and shown["sim_time_s"] > 0.0
    assert "signals/" in " ".join(shown["files"])

    if command == "run":
        _, kept = read_run(out)
        scenario = load_scenario("E4", [f"duration_s={DURATION}", "record=false"])
        whole, outcome, _ = simulate(scenario)
        per_run = ("features_desired",)
    else:
        kept = read_chunks(out / "signals")
        scenario = load_tracking_scenario(
            "tracking", [f"duration_s={DURATION}", "laps=null"]
        )
        simulate_tracking(scenario, out=tmp_path / "whole")
        whole = read_chunks(tmp_path / "whole" / "signals")
        per_run = ()
    assert shown["samples"] == len(kept["t"])
    _assert_prefix(kept, whole, per_run)


@pytest.mark.parametrize(
    "command, name",
    [("run", "SIGTERM"), ("run", "SIGINT"), ("tracking", "SIGTERM")],
)
def test_a_signal_stops_a_run_paced_far_below_real_time(tmp_path, command, name):
    # At a millionth of real time, 0.2 s would take more than two days.
    out = tmp_path / command
    args = [*COMMANDS[command][:-1], "0.2"]
    process = _start([*args, "--set", "simulator.target_realtime_rate=1.0e-6"], out)
    try:
        _wait_for(out / "signals" / "chunk_00000.npz", process)
        process.send_signal(getattr(signal, name))
        stdout, stderr = process.communicate(timeout=30)  # generous
    finally:
        process.kill()
    assert process.returncode == {"SIGINT": 130, "SIGTERM": 143}[name], stderr
    assert "Traceback" not in stderr
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["signal"] == name
