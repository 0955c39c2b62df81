"""Bad input through the command line: every case must exit with status 2
and one line on stderr that names the field, with no traceback and no run
directory left behind.

The corpus is tests/data/bad_scenarios/*.yaml; the first line of each file is
`# expect: exit 2 <fragment of the message>` (the format of the hostile
corpus, tests/cli/test_hostile.py, whose files may also expect exit 0 or 1;
these all expect 2). Robot files it refers to are in its robots/ folder,
relative to the corpus (the commands run there). Every case runs
in-process through the CLI's entry function, cdpr_drake.cli.main; a few
(REAL_PROCESS) also run in a real interpreter, concurrently.
"""

import contextlib
import dataclasses
import io
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from cdpr_drake.cli import main

CORPUS = Path(__file__).parents[1] / "data" / "bad_scenarios"
SCENARIOS = sorted(CORPUS.glob("*.yaml"))
NOT_UTF8 = b"\xff\xfe\x00 not text"

# Other entry points and command-line mistakes: (name, argv, fragment). TMP
# is replaced by a temporary folder holding the files made by _make_files.
COMMANDS = [
    (
        "missing_scenario_file",
        ["run", "--scenario-file", "TMP/missing.yaml"],
        "scenario: cannot read file TMP/missing.yaml (No such file or directory)",
    ),
    (
        "scenario_file_is_a_folder",
        ["run", "--scenario-file", "TMP/folder.yaml"],
        "scenario: cannot read file TMP/folder.yaml (Is a directory)",
    ),
    (
        "scenario_file_not_utf8",
        ["run", "--scenario-file", "TMP/binary.yaml"],
        "scenario: cannot read file TMP/binary.yaml (not UTF-8 text)",
    ),
    (
        "robot_not_utf8",
        ["run", "E4", "--set", "robot=TMP/binary.yaml"],
        "robot: cannot read file TMP/binary.yaml (not UTF-8 text)",
    ),
    ("unknown_experiment", ["run", "E9"], "experiment: expected one of"),
    (
        "name_and_file",
        ["run", "E4", "--scenario-file", "unknown_key.yaml"],
        "experiment: give a name or --scenario-file, not both",
    ),
    ("duration_nan", ["run", "E4", "--duration", "nan"], "--duration: expected"),
    ("duration_inf", ["run", "E4", "--duration", "inf"], "--duration: expected"),
    ("duration_negative", ["run", "E4", "--duration", "-2"], "--duration: expected"),
    ("duration_not_a_number", ["run", "E4", "--duration", "two"], "--duration"),
    ("log_rate_zero", ["run", "E4", "--log-rate", "0"], "--log-rate: expected"),
    ("seed_negative", ["run", "E4", "--seed", "-3"], "seed: expected 0 to"),
    ("set_without_value", ["run", "E4", "--set", "tca.k_c"], "--set: expected"),
    ("set_unknown_key", ["run", "E4", "--set", "tca.gain=1"], "scenario.tca.gain"),
    ("set_nan", ["run", "E4", "--set", "lambda_gain=.nan"], "scenario.lambda_gain"),
    ("set_wrong_shape", ["run", "E4", "--set", "slack_cables=3"], "slack_cables"),
    ("unknown_option", ["run", "E4", "--fast"], "unrecognized arguments: --fast"),
    ("unknown_command", ["fly"], "invalid choice: 'fly'"),
    ("diagram_unknown", ["diagram", "E9", "--out", "TMP/d.dot"], "experiment:"),
    (
        "diagram_bad_file",
        ["diagram", "unknown_key.yaml", "--out", "TMP/d.dot"],
        "scenario.durration_s: unknown key",
    ),
    (
        "plant_demo_bad_robot",
        ["plant-demo", "--robot", "robots/zero_mass.yaml", "--no-plot"],
        "robot.mass_kg: expected a positive",
    ),
    (
        "plant_demo_robot_not_utf8",
        ["plant-demo", "--robot", "TMP/binary.yaml", "--no-plot"],
        "robot: cannot read file TMP/binary.yaml",
    ),
    ("plant_demo_duration", ["plant-demo", "--duration", "0"], "--duration"),
]
if os.geteuid() != 0:  # root reads a file without read permission
    COMMANDS.append(
        (
            "scenario_file_unreadable",
            ["run", "--scenario-file", "TMP/secret.yaml"],
            "scenario: cannot read file TMP/secret.yaml (Permission denied)",
        )
    )


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: exit 2 "), path.name
    return first[len("# expect: exit 2 ") :]


def _make_files(tmp: Path) -> None:
    (tmp / "folder.yaml").mkdir()
    (tmp / "binary.yaml").write_bytes(NOT_UTF8)
    secret = tmp / "secret.yaml"
    secret.write_text("duration_s: 1.0\n")
    secret.chmod(0)


# Cases also run as `python -m cdpr_drake` (each a second of imports).
REAL_PROCESS = ("unknown_command", "duration_nan", "plant_demo_bad_robot", "nan_pose")


@dataclasses.dataclass
class Completed:
    """What the checks read of a process: exit status and stderr."""

    returncode: int
    stderr: str


def _in_process(argv) -> Completed:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv)
        except SystemExit as e:  # argparse's usage errors
            status = e.code
    return Completed(status, err.getvalue())


def _cli(argv):
    return subprocess.run(
        [sys.executable, "-m", "cdpr_drake", *argv],
        cwd=CORPUS,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])},
    )


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Runs every case once in-process, and the REAL_PROCESS ones also in a
    real interpreter, concurrently; {name: (argv, in-process result, real
    process or None)}."""
    tmp = tmp_path_factory.mktemp("bad_input")
    _make_files(tmp)
    jobs = {}
    for path in SCENARIOS:
        out = tmp / "runs" / path.stem
        argv = ["run", "--scenario-file", path.name, "--no-record"]
        jobs[path.stem] = [*argv, "--out", str(out)]
    for name, argv, _ in COMMANDS:
        argv = [a.replace("TMP", str(tmp)) for a in argv]
        if argv[0] in ("run", "plant-demo") and "--out" not in argv:
            argv += ["--no-record", "--out", str(tmp / "runs" / name)]
        jobs[name] = argv
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        real = {k: pool.submit(_cli, jobs[k]) for k in REAL_PROCESS}
        old = os.getcwd()
        os.chdir(CORPUS)
        try:
            here = {k: _in_process(argv) for k, argv in jobs.items()}
        finally:
            os.chdir(old)
        yield (
            tmp,
            {
                k: (jobs[k], here[k], real[k].result() if k in real else None)
                for k in jobs
            },
        )


def _check(tmp, name, argv, process, fragment):
    fragment = fragment.replace("TMP", str(tmp))
    lines = process.stderr.strip().splitlines()
    assert process.returncode == 2, (argv, process.stderr)
    assert len(lines) == 1, process.stderr
    assert "Traceback" not in process.stderr
    assert fragment in lines[0], lines[0]
    # Bad input is refused before anything is written.
    assert not (tmp / "runs" / name).exists()


def test_the_corpus_is_large_enough():
    assert len(SCENARIOS) >= 30
    assert len({_expected(p) for p in SCENARIOS}) >= 30


def _check_both(tmp, name, argv, here, real, fragment):
    _check(tmp, name, argv, here, fragment)
    if real is not None:
        _check(tmp, name, argv, real, fragment)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_bad_scenario_file(results, path):
    tmp, by_name = results
    _check_both(tmp, path.stem, *by_name[path.stem], _expected(path))


@pytest.mark.parametrize(
    "name, fragment", [(n, f) for n, _, f in COMMANDS], ids=[c[0] for c in COMMANDS]
)
def test_bad_command_line(results, name, fragment):
    tmp, by_name = results
    _check_both(tmp, name, *by_name[name], fragment)


def test_some_cases_ran_in_a_real_process(results):
    _, by_name = results
    assert all(by_name[k][2] is not None for k in REAL_PROCESS)
