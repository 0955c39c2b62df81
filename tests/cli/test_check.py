"""`cdpr-drake check FILE`: each kind of file validated without a run, the
kind read from the content, and every file of the bad-scenario corpus
refused with the message (and exit status 2) the run gives."""

from pathlib import Path

import pytest

from analysis.check import check_file, detect_kind
from cdpr_drake.cli import main

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "data" / "bad_scenarios"

GOOD = [
    ("cdpr_drake/scenarios/E4.yaml", "scenario", "a valid scenario (E4: robot"),
    ("cdpr_drake/scenarios/tracking.yaml", "tracking", "a valid tracking scenario"),
    ("cdpr_drake/robots/acrobot.yaml", "robot", "a valid robot (acrobot: 8 cables"),
    ("tests/data/caspr/CAROCA", "caspr", "a valid CASPR model (CAROCA: 8 cables"),
    ("analysis/sweeps/e4_kc_slack.yaml", "sweep", "a valid sweep spec (e4_kc_slack:"),
]

FAULTS = """\
- kind: cable_break
  cable: 3
  t_start: 2.0
- kind: sensor_stuck
  cable: 1
  t_start: 1.0
  t_end: 2.0
  value: 5.0
"""


@pytest.mark.parametrize("path, kind, said", GOOD)
def test_a_good_file_of_each_kind(path, kind, said, capsys):
    assert detect_kind(ROOT / path) == kind
    assert main(["check", str(ROOT / path)]) == 0
    assert said in capsys.readouterr().out
    # --kind agrees.
    assert main(["check", str(ROOT / path), "--kind", kind]) == 0


def test_a_fault_list(tmp_path, capsys):
    path = tmp_path / "faults.yaml"
    path.write_text(FAULTS)
    assert detect_kind(path) == "faults"
    assert check_file(path) == ("faults", "2 faults")
    bad = tmp_path / "bad.yaml"
    bad.write_text(FAULTS.replace("t_end: 2.0", "t_end: 0.5"))
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == (
        "cdpr-drake: error: faults[1].t_end: expected a time after t_start "
        "(1.0), got 0.5\n"
    )


def test_the_wrong_kind_is_refused_by_that_kind(tmp_path, capsys):
    path = tmp_path / "faults.yaml"
    path.write_text(FAULTS)
    assert main(["check", str(path), "--kind", "robot"]) == 2
    assert capsys.readouterr().err.startswith("cdpr-drake: error: robot: expected")
    assert main(["check", str(tmp_path / "missing.yaml")]) == 2
    assert "FILE: no such file" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted(CORPUS.glob("*.yaml")), ids=lambda p: p.stem)
def test_the_bad_corpus_is_refused_as_the_run_refuses_it(path, capsys, monkeypatch):
    # Each file's first line: "# expect: exit 2 MESSAGE" (tests/cli/test_bad_input).
    expect = path.read_text().splitlines()[0].removeprefix("# expect: exit 2 ")
    monkeypatch.chdir(CORPUS)
    assert main(["check", path.name]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expect in err, err
