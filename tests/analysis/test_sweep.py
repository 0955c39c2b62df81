"""Sweeps on dask.distributed: spec loading and refusals,
sample generation, a 2×2 grid on a real LocalCluster of 2 workers with a
failing sample, re-running (skips), reproducibility, the CLI."""

import csv
import json

import pytest

pytest.importorskip("dask.distributed")

from analysis.sweep import load_spec, make_samples, sweep
from cdpr_drake.cli import main  # noqa: E402
from cdpr_drake.common.errors import ConfigError

# 1 s runs after a 1 s settle; the second max-speed value fails every run
# at its first check (the servo moves the platform at a few cm/s).
TINY = """
name: tiny
scenario: E4
overrides: [duration_s=1.0, settle_s=1.0]
grid:
  - key: tca.k_c
    values: [0.02, 0.04]
  - key: end.max_speed_m_per_s
    values: [1.0, 1e-4]
"""


def _spec(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    spec = load_spec(_spec(tmp, TINY))
    out = tmp / "out"
    return spec, out, sweep(spec, out, workers=2)


def test_grid_rows_and_files(tiny):
    spec, out, table = tiny
    assert [r["name"] for r in table] == ["0000", "0001", "0002", "0003"]
    assert [(r["param:tca.k_c"], r["param:end.max_speed_m_per_s"]) for r in table] == [
        (0.02, 1.0),
        (0.02, "1e-4"),
        (0.04, 1.0),
        (0.04, "1e-4"),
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
        meta = json.loads((out / r["name"] / "meta.json").read_text())
        assert meta["scenario"]["tca"]["k_c"] == r["param:tca.k_c"]
    assert list((out / "figures").glob("*.png"))


def test_failed_samples_are_recorded_and_the_rest_run(tiny):
    _, _, table = tiny
    ok = [r for r in table if r["param:end.max_speed_m_per_s"] == 1.0]
    failed = [r for r in table if r not in ok]
    assert all(r["status"] == "ok" for r in ok)
    assert all(r["status"] == "failed" for r in failed)
    assert all("unstable" in r["failure"] for r in failed)
    # TCA at 0.04 m/(N s) recovers C2 within the second, 0.02 not yet.
    assert ok[1]["recovery_C2_s"] is not None


def test_rerun_skips_finished_samples_and_is_reproducible(tiny):
    spec, out, table = tiny
    again = sweep(spec, out, workers=2, plots=False)
    assert all(r["skipped"] for r in again)
    keys = ("status", "stable_fraction", "final_pose_error_m", "peak_tension_N")
    for a, b in zip(table, again, strict=True):
        assert [a.get(k) for k in keys] == [b.get(k) for k in keys]


def test_same_spec_same_results_in_a_new_folder(tiny, tmp_path):
    spec, _, table = tiny
    spec.grid = spec.grid[:1]
    spec.grid[0].values = [0.04]
    spec.overrides = spec.overrides + ["end.max_speed_m_per_s=1.0"]
    (row,) = sweep(spec, tmp_path / "again", workers=1, plots=False)
    assert not row["skipped"]
    for k in ("stable_fraction", "final_pose_error_m", "recovery_C2_s"):
        assert row[k] == table[2][k], k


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
    ],
)
def test_bad_specs_are_refused_naming_the_field(tmp_path, text, field):
    with pytest.raises(ConfigError, match=f"^{field}"):
        make_samples(load_spec(_spec(tmp_path, text)))


def test_cli_refuses_a_bad_spec_with_exit_2(tmp_path, capsys):
    path = _spec(tmp_path, "grid: [{key: tca.k_c, values: [-1]}]")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid[0].values[0]" in err[0]
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2


def test_cli_on_an_existing_scheduler(tmp_path, capsys):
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
