"""`cdpr-drake reproduce` end to end on the default E1-E6, and the paper's
findings (Sec. IV-B/C, docs/notes.md, section 5) as validation tests on those runs.

One full reproduce (six 10 s runs, two at a time) serves every test here:
it is the command users run, and the findings need the whole trajectories.
"""

import copy
import json

import pytest

from analysis.metrics import stability_offline
from analysis.reproduce import EXPERIMENTS, Evidence, evaluate
from cdpr_drake.cli import main
from cdpr_drake.simulation.metrics import METRIC_FIELDS
from cdpr_drake.simulation.run_dir import read_run


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--jobs", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def summary(out):
    return json.loads((out / "summary.json").read_text())


def test_writes_runs_figures_summary_and_report(out, summary):
    for name in EXPERIMENTS:
        meta, _ = read_run(out / name)
        assert meta["status"] == "ok"
        assert meta["scenario"]["camera"]["mode"] == "geometric"
        metrics = json.loads((out / name / "metrics.json").read_text())
        assert set(metrics) == METRIC_FIELDS
        assert metrics == summary[name]
    for fig in ("fig6_cables", "fig7_image_path", "fig8_pose_error", "fig9_stability"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 0
        assert (out / "figures" / f"{fig}.svg").stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "| where | the paper | this simulation | verdict |" in report
    rows = json.loads((out / "findings.json").read_text())
    assert {r["verdict"] for r in rows} <= {"PASS", "DIFFERS"}
    for r in rows:
        assert f"| {r['paper']} | {r['simulation']} | {r['verdict']} |" in report


def test_verdicts_come_from_the_data(out, summary):
    runs = {name: read_run(out / name) for name in EXPERIMENTS}
    stability = {n: stability_offline(*runs[n]) for n in ("E3", "E5")}
    finding = "image-path drift grows with slack without TCA: E5 > E3 > E4"

    def verdict(s):
        rows = evaluate(Evidence(runs, s, stability))
        return next(r["verdict"] for r in rows if r["paper"] == finding)

    swapped = copy.deepcopy(summary)
    swapped["E5"]["image_path_max_deviation"] = 0.0
    assert verdict(swapped) != verdict(summary)


def test_bad_experiment_is_one_line_exit_2(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--experiments", "E9"]) == 2
    assert "--experiments" in capsys.readouterr().err


# --- the paper's findings  ----------------------------------------


def _recovered(summary, name):
    times = summary[name]["slack_recovery_time_s"]
    assert set(times) == {"C1", "C2"}  # the two cables lengthened at the start
    return max(times.values()) if None not in times.values() else None


def test_tca_recovers_and_8_cm_takes_longer(summary):
    e4, e6 = _recovered(summary, "E4"), _recovered(summary, "E6")
    assert e4 is not None and e6 is not None
    assert 1.5 <= e6 / e4 <= 2.5


@pytest.mark.parametrize("name", ["E3", "E5"])
def test_without_tca_three_or_more_cables_slack(summary, name):
    assert summary[name]["max_slack_cables"] >= 3
    assert summary[name]["stable_fraction"] < 1.0


def _unstable_time(metrics):
    return sum(b - a for a, b in metrics["unstable_intervals"])


def test_8_cm_slack_loses_stability_longer_than_4_cm(summary):
    assert _unstable_time(summary["E5"]) > _unstable_time(summary["E3"]) > 0


@pytest.mark.parametrize("name", ["E1", "E2"])
def test_no_slack_is_stable_throughout(summary, name):
    assert summary[name]["stable_fraction"] == 1.0
    assert summary[name]["unstable_intervals"] == []


@pytest.mark.xfail(
    strict=True,
    reason="the model loses Π > 0 in the first 1-2 s with TCA (start transient "
    "slackens C5/C6 while C1/C2 are slack; near-singular six-cable sets near "
    "recovery), where the paper saw none; see report.md",
)
@pytest.mark.parametrize("name", ["E4", "E6"])
def test_tca_is_stable_throughout(summary, name):
    assert summary[name]["stable_fraction"] == 1.0


def test_final_pose_error_grows_with_slack_and_tca_reduces_it(summary):
    err = {n: summary[n]["final_pose_error_m"] for n in EXPERIMENTS}
    assert err["E5"] > err["E3"] > max(err["E4"], err["E6"])


def test_image_drift_grows_with_slack(summary):
    dev = {n: summary[n]["image_path_max_deviation"] for n in EXPERIMENTS}
    assert dev["E5"] > dev["E3"] > dev["E4"]
