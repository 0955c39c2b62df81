"""A run directory has one owner: a run locks its directory while it writes,
a second run on the same directory is refused (exit 2, one line naming the
pid that holds it), and a reused run directory keeps nothing of the run
before. A folder that is not a run directory is never emptied."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cdpr_drake.cli import main
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.simulation.run_dir import LOCK_FILE, RunDirectory, claim

ROOT = Path(__file__).parents[2]


def _start(experiment: str, out: Path) -> subprocess.Popen:
    # Paced at real time (which changes no value): it lasts 30 s unless ended.
    args = ["run", experiment, "--no-record", "--duration", "30"]
    args += ["--set", "simulator.target_realtime_rate=1.0", "--out", str(out)]
    return subprocess.Popen(
        [sys.executable, "-m", "cdpr_drake", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def test_two_runs_on_one_directory_one_runs_the_other_exits_2(tmp_path):
    out = tmp_path / "shared"
    runs = {e: _start(e, out) for e in ("E1", "E4")}  # at the same time
    try:
        deadline = time.monotonic() + 120
        while all(p.poll() is None for p in runs.values()):
            assert time.monotonic() < deadline, "neither run was refused"
            time.sleep(0.05)
        loser = next(e for e, p in runs.items() if p.poll() is not None)
        winner = next(e for e in runs if e != loser)
        stdout, stderr = runs[loser].communicate()
        assert runs[loser].returncode == 2, stderr
        assert runs[winner].poll() is None  # the other one runs on
        runs[winner].terminate()
        runs[winner].communicate(timeout=60)
    finally:
        for p in runs.values():
            p.kill()
            p.wait()
    assert runs[winner].returncode == 143  # SIGTERM: interrupted
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert f"another run (pid {runs[winner].pid} on " in lines[0]
    assert stdout == ""  # nothing run, nothing printed
    meta = json.loads((out / "meta.json").read_text())
    assert meta["experiment"] == winner and meta["pid"] == runs[winner].pid
    assert meta["status"] == "interrupted"


def test_a_held_directory_is_refused_naming_its_pid(tmp_path):
    held = claim(tmp_path / "run")
    try:
        with pytest.raises(ConfigError, match=f"another run \\(pid {os.getpid()} "):
            claim(tmp_path / "run")
    finally:
        held.close()
    claim(tmp_path / "run").close()  # free again once released


def test_a_reused_run_directory_keeps_nothing_of_the_run_before(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "E1", "--no-record", "--duration", "0.2", "--out", str(out)]
    assert main(args) == 0
    # What another run would have left: a replay, a figure, a stale chunk.
    (out / "recording.html").write_text("<html>E4</html>")
    (out / "signals").mkdir()
    (out / "signals" / "chunk_00000.npz").write_bytes(b"stale")
    assert main(args) == 0  # the same process: the first run released its lock
    names = {p.name for p in out.iterdir()}
    assert {LOCK_FILE, "meta.json", "signals.npz"} <= names
    assert not names & {"recording.html", "signals"}


def test_a_folder_that_is_not_a_run_directory_is_refused_untouched(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="expected an empty folder or a run dir"):
        RunDirectory(tmp_path, "E1", {}, 0)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]
    with pytest.raises(ConfigError, match="expected a folder, got a file"):
        RunDirectory(tmp_path / "notes.txt", "E1", {}, 0)


def test_the_cli_refuses_a_foreign_folder_in_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    status = main(["run", "E1", "--no-record", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and str(tmp_path) in err[0]
    assert (tmp_path / "notes.txt").read_text() == "mine"
