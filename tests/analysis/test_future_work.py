"""The future-work study at --quick: its files, and every finding's verdict
computed from its runs."""

import json

import pytest

from analysis import future_work
from analysis.future_work import FINDINGS, Runs, evaluate_findings


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("future-work")
    rows = future_work.future_work(out, quick=True, jobs=2)
    return out, rows


def test_quick_study_writes_its_files(study):
    out, rows = study
    for name in ("summary.json", "findings.json", "report.md"):
        assert (out / name).is_file()
    assert len(rows) == len(FINDINGS)
    plan = future_work.run_plan(quick=True)
    for s, runs in plan.items():
        for run in runs:
            assert (out / s / run / "metrics.json").is_file()
    report = (out / "report.md").read_text()
    for title in future_work.TITLES.values():
        assert title in report
    assert "What the model leaves out" in report


def test_every_verdict_is_computed_from_its_runs(study):
    out, rows = study
    stored = json.loads((out / "findings.json").read_text())
    runs = Runs(out)
    assert evaluate_findings(runs) == stored
    answered = [r for r in stored if r["verdict"] != "n/a"]
    assert answered  # the quick runs answer some findings
    for r in stored:
        assert r["verdict"] in ("YES", "NO", "n/a")
        present = all(key in runs.metrics for key in r["runs"])
        assert present == (r["verdict"] != "n/a"), r["question"]


def test_a_verdict_follows_its_run(study):
    out, _ = study
    runs = Runs(out)
    key = "acrobot/E1_real"
    question = next(f for f in FINDINGS if f["needs"] == (key,))
    runs.metrics[key].update(final_pose_error_m=0.03, final_pose_error_deg=2.0)
    assert question["verdict"](runs)
    runs.metrics[key].update(final_pose_error_m=0.005)
    assert not question["verdict"](runs)


def test_the_plan_names_every_run_a_finding_needs():
    planned = {f"{s}/{r}" for s, runs in future_work.run_plan().items() for r in runs}
    for f in FINDINGS:
        assert set(f["needs"]) <= planned, f["question"]
