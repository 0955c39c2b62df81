"""Sweeps: spec loading and refusals (a spec larger than --max-runs, a name
that is a path), sample generation, a 2×2 grid on 2 local worker processes
with failing samples, re-running (skips), reproducibility, the CLI, a dask
cluster; and sweeps that survive: a sample that hangs (its wall-time limit)
or whose worker is killed does not stop the others, an interrupted
(SIGINT) or killed (SIGKILL) sweep leaves a table of each sample's status
and no worker process, and resumed it ends with the table of an
uninterrupted sweep."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis.sweep import (
    DEFAULT_MAX_RUNS,
    check_size,
    finished_result,
    load_spec,
    make_samples,
    sweep,
)
from cdpr_drake.cli import main
from cdpr_drake.common.errors import ConfigError

ROOT = Path(__file__).parents[2]

# 0.5 s runs after a 0.5 s settle; the second max-speed value fails every
# run at its first check (the servo moves the platform at a few cm/s).
TINY = """
name: tiny
scenario: E4
overrides: [duration_s=0.5, settle_s=0.5]
grid:
  - key: tca.k_c
    values: [0.02, 0.04]
  - key: end.max_speed_m_per_s
    values: [1.0, 1e-4]
"""

# Paced at real time (pacing changes no value), so that a sample lasts a
# second of wall time and a signal sent once the first result is on disk
# finds the others running or pending.
PACED = """
name: paced
scenario: E2
overrides: [duration_s=1.0, settle_s=0.2, simulator.target_realtime_rate=1.0]
grid:
  - key: seed
    values: [1, 2, 3, 4, 5, 6]
"""

# Compared between sweeps: every field but whether the row was skipped (a
# resumed sample) and the wall time.
UNCOMPARED = ("skipped", "wall_time_s")

WAIT_S = 120  # a guard against a hang, not a measure of speed


def _spec(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _comparable(table):
    return [{k: v for k, v in r.items() if k not in UNCOMPARED} for r in table]


def _cli(argv):
    return subprocess.Popen(
        [sys.executable, "-m", "cdpr_drake", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _wait_for(condition, what):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < deadline, f"no {what} after {WAIT_S} s"
        time.sleep(0.1)


def _alive(pid: int) -> bool:
    """A process that exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _statuses(out: Path) -> dict:
    rows = json.loads((out / "summary.json").read_text())["samples"]
    return {r["name"]: r["status"] for r in rows}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    spec = load_spec(_spec(tmp, TINY))
    out = tmp / "out"
    return spec, out, sweep(spec, out, workers=2)


@pytest.fixture(scope="module")
def paced(tmp_path_factory):
    """The PACED spec's path and its uninterrupted table."""
    tmp = tmp_path_factory.mktemp("paced")
    path = _spec(tmp, PACED)
    return path, sweep(load_spec(path), tmp / "out", workers=2, plots=False)


def test_grid_rows_and_files(tiny):
    spec, out, table = tiny
    assert [r["name"] for r in table] == ["0000", "0001", "0002", "0003"]
    assert [(r["param:tca.k_c"], r["param:end.max_speed_m_per_s"]) for r in table] == [
        (0.02, 1.0),
        (0.02, 1e-4),
        (0.04, 1.0),
        (0.04, 1e-4),
    ]
    for name in ("summary.csv", "summary.json", "spec.yaml", "sweep.json"):
        assert (out / name).exists()
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows] == ["0000", "0001", "0002", "0003"]
    assert {"status", "failure", "recovery_time_s", "stable_fraction"} <= set(rows[0])
    assert len(json.loads((out / "summary.json").read_text())["samples"]) == 4
    for r in table:
        assert (out / r["name"] / "metrics.json").exists()
        assert (out / "results" / f"{r['name']}.json").exists()
        meta = json.loads((out / r["name"] / "meta.json").read_text())
        assert meta["scenario"]["tca"]["k_c"] == r["param:tca.k_c"]
    assert list((out / "figures").glob("*.png"))
    info = json.loads((out / "sweep.json").read_text())
    assert info["status"] == "done" and info["counts"] == {"ok": 2, "failed": 2}
    assert info["worker_pids"] == [] and info["running"] == {}


def test_failed_samples_are_recorded_and_the_rest_run(tiny):
    _, _, table = tiny
    ok = [r for r in table if r["param:end.max_speed_m_per_s"] == 1.0]
    failed = [r for r in table if r not in ok]
    assert all(r["status"] == "ok" for r in ok)
    assert all(r["status"] == "failed" for r in failed)
    assert all("unstable" in r["failure"] for r in failed)


def test_rerun_skips_finished_samples_and_is_reproducible(tiny):
    spec, out, table = tiny
    again = sweep(spec, out, workers=2, plots=False)
    assert all(r["skipped"] for r in again)
    assert _comparable(again) == _comparable(table)


def test_a_changed_scenario_is_run_again(tiny, tmp_path):
    spec, out, table = tiny
    other = load_spec(_spec(tmp_path, TINY.replace("0.02, 0.04", "0.02, 0.05")))
    samples = make_samples(other)
    assert samples[0].scenario_sha256 != samples[2].scenario_sha256
    assert finished_result(out, samples[0]) is not None
    assert finished_result(out, samples[2]) is None  # k_c 0.05, not 0.04


def test_monte_carlo_seeds_come_from_the_spec(tmp_path):
    text = """
scenario: E4
grid:
  - key: slack_m
    values: [0.02, 0.04]
monte_carlo:
  samples: 3
  seed: 5
  parameters:
    - key: tca.k_c
      distribution: !Uniform {min: 0.02, max: 0.06}
"""
    a = make_samples(load_spec(_spec(tmp_path, text)))
    b = make_samples(load_spec(_spec(tmp_path, text, "b.yaml")))
    assert len(a) == 6
    assert [s.params for s in a] == [s.params for s in b]
    seeds = [s.params["seed"] for s in a]
    assert len(set(seeds[:3])) == 3 and seeds[:3] == seeds[3:]
    assert all(0.02 <= s.params["tca.k_c"] <= 0.06 for s in a)
    c = make_samples(load_spec(_spec(tmp_path, text.replace("seed: 5", "seed: 6"))))
    assert [s.params["seed"] for s in c] != seeds


def test_model_error_scale(tmp_path):
    text = """
scenario: E4
grid:
  - key: model_error_scale
    values: [0.0, 2.0]
"""
    from cdpr_drake.model.scenario import load_scenario

    zero, two = make_samples(load_spec(_spec(tmp_path, text)))
    s0 = load_scenario("E4", zero.overrides).model_errors
    s2 = load_scenario("E4", two.overrides).model_errors
    assert s0.exit_point_error_m.stddev == 0.0
    assert s2.exit_point_error_m.stddev == pytest.approx(0.004)
    assert (s2.cable_EA_scale.min, s2.cable_EA_scale.max) == pytest.approx((0.8, 1.2))


@pytest.mark.parametrize(
    "text, field",
    [
        ("grid: [{key: tca.k_c, values: [0.02, -1]}]", r"grid\[0\].values\[1\]"),
        ("grid: [{key: tca.rate_hz, values: [1000]}]", r"grid\[0\].values\[0\]"),
        ("grid: [{key: nope, values: [1]}]", r"grid\[0\].values\[0\]"),
        ("grid: [{key: tca.k_c, values: []}]", r"grid\[0\].values"),
        ("grid: [{key: tca.k_c}, {key: tca.k_c, values: [1]}]", r"grid\[0\].values"),
        ("grid: [{kee: tca.k_c}]", r"sweep.grid\[0\].kee"),
        ("monte_carlo: {samples: 0}", "monte_carlo.samples"),
        ("scenario: E9", "scenario"),
        ("overrides: [tca.k_c=x]", "overrides"),
        ("grid: [{key: model_error_scale, values: [-1]}]", r"grid\[0\].values\[0\]"),
        ("monte_carlo: {samples: 1000000}", "sweep: 1000000 samples"),
        ("name: ../elsewhere", "sweep.name: expected a name, not a path"),
        ("name: a/b", "sweep.name: expected a name, not a path"),
    ],
)
def test_bad_specs_are_refused_naming_the_field(tmp_path, text, field):
    with pytest.raises(ConfigError, match=f"^{field}"):
        make_samples(load_spec(_spec(tmp_path, text)))


def test_max_runs_counts_before_making_samples(tmp_path):
    axis = "[" + ", ".join(str(0.01 + i * 1e-4) for i in range(101)) + "]"
    text = f"grid: [{{key: tca.k_c, values: {axis}}}, {{key: slack_m, values: {axis}}}]"
    spec = load_spec(_spec(tmp_path, text))
    with pytest.raises(ConfigError, match=r"^sweep: 10201 samples \(101 × 101\)"):
        check_size(spec)
    assert check_size(spec, max_runs=10201) == 10201
    assert DEFAULT_MAX_RUNS < 10201
    with pytest.raises(ConfigError, match="--max-runs"):
        check_size(spec, max_runs=0)


def test_cli_refuses_a_bad_spec_with_exit_2(tmp_path, capsys):
    path = _spec(tmp_path, "grid: [{key: tca.k_c, values: [-1]}]")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid[0].values[0]" in err[0]
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2
    big = _spec(tmp_path, "monte_carlo: {samples: 2000}", "big.yaml")
    assert main(["sweep", str(big), "--out", str(tmp_path / "b"), "--max-runs", "5"])
    assert "2000 samples" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
    for flag, value in [("--workers", "0"), ("--sample-wall-limit", "-1")]:
        argv = ["sweep", str(path), "--out", str(tmp_path / "o"), flag, value]
        assert main(argv) == 2
        assert flag in capsys.readouterr().err


def test_a_hanging_or_killed_sample_does_not_stop_the_others(tmp_path):
    """Three samples on three workers: one unpaced (ends in a second), two
    paced for 10 s; the test kills one of those workers, the other is killed
    at its wall-time limit. The sweep ends with each one's reason."""
    path = _spec(
        tmp_path,
        "scenario: E2\noverrides: [duration_s=10.0, settle_s=0.2]\n"
        "grid: [{key: simulator.target_realtime_rate, values: [0.0, 1.0, 0.9]}]\n",
    )
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "3"]
    process = _cli([*argv, "--sample-wall-limit", "5"])

    def running():
        try:
            info = json.loads((out / "sweep.json").read_text())
        except (OSError, ValueError):
            return None
        return info["running"].get("0001")

    _wait_for(running, "running sample 0001")
    os.kill(running(), signal.SIGKILL)
    _, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, err
    rows = json.loads((out / "summary.json").read_text())["samples"]
    assert [r["status"] for r in rows] == ["ok", "killed", "failed"]
    assert "killed by SIGKILL" in rows[1]["failure"]
    assert "wall time" in rows[2]["failure"]
    assert not (out / "results" / "0001.json").exists()  # a rerun runs it


def test_an_interrupted_then_killed_sweep_resumes_to_the_uninterrupted_table(
    paced, tmp_path
):
    """SIGINT once the first result is on disk: exit 130, a table of each
    sample's status, nothing "running". Rerun, SIGKILL once the next
    result is on disk: no worker remains. Resumed, the table equals the
    uninterrupted sweep's."""
    path, reference = paced
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "2"]

    def results():
        return len(list((out / "results").glob("*.json")))

    process = _cli(argv)
    _wait_for(lambda: results() >= 1, "first result")
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 130, err
    assert "interrupted (SIGINT)" in err and "Traceback" not in err
    statuses = _statuses(out)
    assert "ok" in statuses.values() and "running" not in statuses.values()
    assert {"interrupted", "pending"} & set(statuses.values())
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"

    first = results()
    process = _cli(argv)
    _wait_for(lambda: results() > first, "a result of the rerun")
    workers = json.loads((out / "sweep.json").read_text())["worker_pids"]
    assert workers
    process.kill()
    process.communicate(timeout=WAIT_S)
    _wait_for(lambda: not any(_alive(pid) for pid in workers), "end of the workers")
    if results() < len(reference):
        assert set(_statuses(out).values()) != {"ok"}

    resumed = sweep(load_spec(path), out, workers=2, plots=False)
    assert resumed[0]["skipped"]
    assert _comparable(resumed) == _comparable(reference)


def test_cli_on_an_existing_scheduler(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    from dask.distributed import LocalCluster

    path = _spec(
        tmp_path,
        "scenario: E2\noverrides: [duration_s=0.5, settle_s=0.5]\n"
        "grid: [{key: seed, values: [1, 2]}]\n",
    )
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        argv = ["sweep", str(path), "--out", str(tmp_path / "o")]
        assert main([*argv, "--scheduler", cluster.scheduler_address]) == 0
    assert "2 of 2 ok" in capsys.readouterr().out
    assert len(list((tmp_path / "o" / "results").glob("*.json"))) == 2
