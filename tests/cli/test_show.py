"""`cdpr-drake show RUN_DIR [--json]`: the status (ok, failed, interrupted,
running, or killed for a "running" run whose process is gone), the
simulated time reached, the sample count and the file list."""

import json
import os
import socket
import subprocess
import sys
import time

import pytest

from cdpr_drake.cli import main
from cdpr_drake.common.files import write_json
from cdpr_drake.simulation.run_dir import LOCK_FILE, STALE_HEARTBEAT_S, RunDirectory


def _show(path, capsys, *extra):
    capsys.readouterr()
    status = main(["show", str(path), *extra])
    return status, capsys.readouterr()


def _json(path, capsys) -> dict:
    status, captured = _show(path, capsys, "--json")
    assert status == 0, captured.err
    return json.loads(captured.out)


def test_an_ok_run(tmp_path, capsys):
    out = tmp_path / "E1"
    assert (
        main(["run", "E1", "--no-record", "--duration", "0.4", "--out", str(out)]) == 0
    )
    d = _json(out, capsys)
    assert d["status"] == "ok" and d["failure"] is None
    assert d["experiment"] == "E1"
    assert d["sim_time_s"] == pytest.approx(0.4)
    assert d["samples"] == 11  # 25 Hz from t = 0
    assert {"meta.json", "signals.npz"} <= set(d["files"])
    assert LOCK_FILE not in d["files"] and d["files"] == sorted(d["files"])
    assert d["pid"] == os.getpid() and d["host"] == socket.gethostname()
    status, captured = _show(out, capsys)
    lines = captured.out.strip().splitlines()
    assert status == 0 and lines[0].startswith(f"{out}: ok, E1: 0.40 s simulated")
    assert "11 samples" in lines[0] and lines[1].startswith("  files: meta.json")


def test_a_failed_run(tmp_path, capsys):
    out = tmp_path / "E4"
    args = ["run", "E4", "--no-record", "--duration", "1", "--out", str(out)]
    assert main([*args, "--set", "end.max_speed_m_per_s=0.0001"]) == 1
    d = _json(out, capsys)
    assert d["status"] == "failed" and d["failure"].startswith("the platform is")
    assert 0.0 < d["sim_time_s"] < 1.0 and d["samples"] >= 1


def _running(path, **fields) -> dict:
    """A meta.json that says "running", as a killed run leaves it."""
    path.mkdir()
    meta = {"experiment": "E4", "status": "running", "failure": None}
    meta.update(fields)
    write_json(path / "meta.json", meta)
    return meta


def test_a_running_run_whose_process_is_gone_is_killed(tmp_path, capsys):
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    pid = int(gone.stdout)
    host = socket.gethostname()
    _running(tmp_path / "r", pid=pid, host=host, heartbeat=time.time(), sim_time_s=3.5)
    d = _json(tmp_path / "r", capsys)
    assert (
        d["status"] == "killed" and f"process {pid} on {host} is gone" in d["failure"]
    )
    assert d["sim_time_s"] == 3.5 and d["samples"] == 0


def test_a_run_that_holds_its_directory_is_running(tmp_path, capsys):
    run_dir = RunDirectory(tmp_path / "r", "E4", {}, 0)
    try:
        run_dir.heartbeat(1.25, 0)
        d = _json(tmp_path / "r", capsys)
        assert d["status"] == "running" and d["failure"] is None
        assert d["sim_time_s"] == 1.25
    finally:
        run_dir.release()
    # Released without finishing: what a process that died leaves.
    assert _json(tmp_path / "r", capsys)["status"] == "killed"


@pytest.mark.parametrize("age, status", [(10.0, "running"), (1e4, "killed")])
def test_another_hosts_run_by_its_heartbeat(tmp_path, capsys, age, status):
    assert (age < STALE_HEARTBEAT_S) == (status == "running")
    _running(
        tmp_path / "r", pid=1, host="elsewhere.invalid", heartbeat=time.time() - age
    )
    assert _json(tmp_path / "r", capsys)["status"] == status


def test_an_old_running_meta_without_a_process_is_killed(tmp_path, capsys):
    _running(tmp_path / "r")
    assert _json(tmp_path / "r", capsys)["status"] == "killed"


def test_a_folder_without_meta_is_refused_in_one_line(tmp_path, capsys):
    status, captured = _show(tmp_path, capsys)
    lines = captured.err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and "with meta.json" in lines[0]
    (tmp_path / "meta.json").write_text("{not json")
    status, captured = _show(tmp_path, capsys)
    assert status == 2 and "meta.json: cannot be read" in captured.err
    assert "Traceback" not in captured.err
