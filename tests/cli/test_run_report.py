"""`cdpr-drake run` reports: it writes metrics.json beside the signals and
prints, under its one-line outcome, when the run converged, the final
pose-estimation error, the slack cables' recovery, the time with Π > 0 and
the run directory's files. `reproduce` prints its verdict counts and each
finding that differs."""

import json

from analysis.reproduce import verdict_lines
from cdpr_drake.cli import main
from cdpr_drake.commands import run_summary
from cdpr_drake.simulation.metrics import compute_metrics


def test_run_writes_metrics_and_prints_its_summary(tmp_path, capsys):
    out = tmp_path / "E4"
    args = ["run", "E4", "--no-record", "--duration", "1.5", "--out", str(out)]
    assert main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("E4: ok, 1.50 s simulated") and str(out) in lines[0]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics == json.loads(json.dumps(compute_metrics(out)))
    body = [line.strip() for line in lines[1:]]
    assert body == run_summary(metrics, out)
    recovery = metrics["slack_recovery_time_s"]
    assert set(recovery) == {"C1", "C2"}  # E4's slack cables
    assert body[2] == (
        f"slack recovery: C1 at {recovery['C1']:.2f} s, C2 at {recovery['C2']:.2f} s"
    )
    assert body[-1] == "files: meta.json, metrics.json, signals.npz"


def test_the_summary_lines_of_a_made_up_run(tmp_path):
    (tmp_path / "meta.json").write_text("{}")
    (tmp_path / ".lock").write_text("")
    metrics = {
        "time_to_converge_s": 6.125,
        "final_pose_error_m": 0.0214,
        "final_pose_error_deg": 1.3,
        "slack_recovery_time_s": {"C1": 1.32, "C2": None},
        "stable_fraction": 0.973,
        "unstable_intervals": [[0.5, 0.62], [1.0, 1.16]],
    }
    assert run_summary(metrics, tmp_path) == [
        "converged at 6.12 s",
        "final pose-estimation error 2.14 cm, 1.30 deg",
        "slack recovery: C1 at 1.32 s, C2 never",
        "Π > 0 for 97.3 % of the run (lost for 0.28 s)",
        "files: meta.json",
    ]
    metrics.update(
        time_to_converge_s=None,
        slack_recovery_time_s={},
        stable_fraction=1.0,
        unstable_intervals=[],
    )
    lines = run_summary(metrics, tmp_path)
    assert lines[0] == "not converged" and lines[2] == "no cable slack at the start"
    assert lines[3] == "Π > 0 for 100.0 % of the run"


def test_a_failed_run_keeps_its_one_line_and_metrics(tmp_path, capsys):
    out = tmp_path / "E4"
    args = ["run", "E4", "--no-record", "--duration", "0.3", "--out", str(out)]
    assert main([*args, "--set", "end.max_speed_m_per_s=0.0001"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("E4: failed (the platform is")
    assert (out / "metrics.json").exists()


def test_verdict_lines():
    rows = [
        {"section": "Fig. 6", "paper": "a", "simulation": "1 s", "verdict": "PASS"},
        {"section": "Fig. 8", "paper": "b", "simulation": "2 cm", "verdict": "DIFFERS"},
        {"section": "Fig. 9", "paper": "c", "simulation": "not run", "verdict": "n/a"},
    ]
    assert verdict_lines(rows) == [
        "1 of 3 findings reproduced (PASS), 1 differ (DIFFERS), 1 not run",
        "DIFFERS Fig. 8: b; simulation: 2 cm",
    ]


def test_reproduce_prints_the_verdicts(tmp_path, capsys):
    args = ["reproduce", "--experiments", "E4", "--duration", "1", "--jobs", "1"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = json.loads((tmp_path / "findings.json").read_text())
    assert lines[0] == f"reproduce: 1 runs -> {tmp_path / 'report.md'}"
    assert [line.strip() for line in lines[1:]] == verdict_lines(rows)
    differs = [r for r in rows if r["verdict"] == "DIFFERS"]
    assert len(lines) == 2 + len(differs) and differs
