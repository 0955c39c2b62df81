"""A corpus of hostile input files (tests/data/hostile/) through the command
line: scenarios, fault lists, robots, sweep specs, tracking scenarios and
CASPR models, each with its expected outcome on one of its first lines,

    # expect: exit N [warning: W] [fragment]        (YAML)
    <!-- expect: exit N [warning: W] [fragment] -->  (CASPR XML)

and run through the command its name gives (KINDS): in-process through the
CLI's entry function (cdpr_drake.cli.main), each case under a wall-time
limit, and one case a command in a real subprocess. The outcomes:

- exit 0: the run ended ok (with the warning line W, if given);
- exit 1: meta.json says "failed" with a reason containing the fragment;
- exit 2: one line on stderr (besides warning lines) containing the
  fragment, no traceback, and no run directory made.

Never a hang, never a traceback, and never a file outside --out: every
case runs with its working directory in a temporary tree that holds
nothing else, checked at the end, and the corpus folder is left as it was.
A CASPR case is its `<name>_bodies.xml` (which holds the expect line) with
its `<name>_cables.xml`."""

import contextlib
import io
import json
import os
import re
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from cdpr_drake.cli import main
from cdpr_drake.model import limits

ROOT = Path(__file__).parents[2]
CORPUS = ROOT / "tests" / "data" / "hostile"

# A case that has not ended after this long fails (a guard against a hang;
# the slowest case, a plant demo, takes seconds).
CASE_LIMIT_S = 120

EXPECT = re.compile(
    r"expect: exit (?P<code>[012])(?: warning: (?P<warning>\S+))?"
    r"(?: (?P<fragment>.*))?$"
)


def _argv(path: Path, out: Path) -> list[str]:
    """The command line of a corpus file, by the start of its name."""
    kind, f, o = path.name.split("_", 1)[0], str(path), str(out)
    record = ["--no-record", "--out", o]
    return {
        "scenario": ["run", "--scenario-file", f, *record],
        "faults": ["run", "--scenario-file", f, *record],
        "robot": ["plant-demo", "--robot", f, "--no-plot", "--duration", "0.3"]
        + record,
        "caspr": ["plant-demo", "--robot", "caspr:" + f, "--no-plot"]
        + ["--duration", "0.3", *record],
        "workspace": ["workspace", "--robot", f, "--resolution", "3", "--out", o],
        "tracking": ["tracking", "--scenario-file", f, "--no-plot", "--out", o],
        "sweep": ["sweep", f, "--out", o, "--workers", "1"],
    }[kind]


KINDS = ("scenario", "faults", "robot", "caspr", "workspace", "tracking", "sweep")


def _cases() -> list[Path]:
    return sorted(
        p
        for p in CORPUS.iterdir()
        if p.name.split("_", 1)[0] in KINDS and not p.name.endswith("_cables.xml")
    )


CASES = _cases()


def expected(path: Path) -> tuple[int, str | None, str]:
    """(exit status, warning fragment or None, message fragment) from the
    expect line among the file's first lines."""
    data = path.read_bytes()[:4096]
    utf16 = data[:2] in (b"\xff\xfe", b"\xfe\xff")
    head = data.decode("utf-16" if utf16 else "utf-8", "replace").lstrip("\ufeff")
    for line in head.splitlines()[:3]:
        m = EXPECT.search(line.strip().removesuffix("-->").strip())
        if m:
            return int(m["code"]), m["warning"], (m["fragment"] or "").strip()
    raise AssertionError(f"{path.name}: no expect line")


class Hang(Exception):
    """A case that did not end within CASE_LIMIT_S."""


@contextlib.contextmanager
def _case_limit():
    def on_alarm(signum, frame):
        raise Hang(f"no result after {CASE_LIMIT_S} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_LIMIT_S)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _in_process(argv) -> tuple[int, str]:
    """(exit status, stderr) of cdpr_drake.cli.main(argv); stdout is dropped.
    A warning is printed once per process: the set is cleared for each case."""
    limits._warned.clear()
    err = io.StringIO()
    with (
        _case_limit(),
        contextlib.redirect_stderr(err),
        contextlib.redirect_stdout(io.StringIO()),
    ):
        try:
            status = main(argv)
        except SystemExit as e:  # argparse's usage errors
            status = e.code
    return status, err.getvalue()


def check(path: Path, out: Path, status: int, stderr: str) -> None:
    """The outcome against the file's expect line (the module's docstring)."""
    code, warning, fragment = expected(path)
    lines = [line for line in stderr.splitlines() if line.strip()]
    warnings = [line for line in lines if line.startswith("cdpr-drake: warning: ")]
    others = [line for line in lines if line not in warnings]
    assert "Traceback" not in stderr, stderr
    assert status == code, (status, stderr)
    if warning:
        assert any(warning in line for line in warnings), stderr
    if code == 2:
        assert len(others) == 1, stderr
        assert others[0].startswith("cdpr-drake: error: "), others[0]
        assert fragment in others[0], others[0]
        assert not out.exists(), "bad input is refused before anything is written"
        return
    meta_file = out / "meta.json"
    if code == 1:
        meta = json.loads(meta_file.read_text())
        assert meta["status"] == "failed" and meta["failure"], meta
        assert fragment in meta["failure"], meta["failure"]
        return
    if meta_file.exists():  # run, tracking, plant-demo
        assert json.loads(meta_file.read_text())["status"] == "ok"
    else:  # workspace, sweep
        assert out.is_dir() and any(out.iterdir())


def _tree(path: Path) -> set[str]:
    return {str(p.relative_to(path)) for p in path.rglob("*")}


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """A working directory holding nothing but the cases' --out folders:
    at the end, nothing else may be in it, and the corpus is unchanged."""
    root = tmp_path_factory.mktemp("hostile")
    before = _tree(CORPUS)
    old = os.getcwd()
    os.chdir(root)
    try:
        yield root
    finally:
        os.chdir(old)
    stray = sorted(p for p in _tree(root) if not p.startswith("out"))
    assert not stray, f"files outside --out: {stray}"
    assert _tree(CORPUS) == before, "a case wrote into the corpus folder"


def test_the_corpus_is_large_and_varied():
    kinds = [p.name.split("_", 1)[0] for p in CASES]
    assert len(CASES) >= 150
    for kind in KINDS:
        assert kinds.count(kind) >= 5, kind
    outcomes = [expected(p)[0] for p in CASES]
    assert {0, 1, 2} <= set(outcomes)
    assert len({expected(p)[2] for p in CASES if expected(p)[0] == 2}) >= 100


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_a_hostile_file(sandbox, path):
    out = sandbox / "out" / path.stem
    status, stderr = _in_process(_argv(path, out))
    check(path, out, status, stderr)


def _one_case_a_command() -> list[Path]:
    """The first refused case of each command (run, plant-demo, workspace,
    tracking, sweep): fast, and enough to show the real entry point."""
    chosen = {}
    for path in CASES:
        command = _argv(path, Path("o"))[0]
        if command not in chosen and expected(path)[0] == 2:
            chosen[command] = path
    return list(chosen.values())


def test_one_case_a_command_in_a_real_process(tmp_path):
    def run(path):
        out = tmp_path / "out" / path.stem
        process = subprocess.run(
            [sys.executable, "-m", "cdpr_drake", *_argv(path, out)],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=CASE_LIMIT_S,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        return path, out, process

    cases = _one_case_a_command()
    assert len(cases) == 5
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        for path, out, process in pool.map(run, cases):
            check(path, out, process.returncode, process.stderr)
    assert {p.name for p in tmp_path.iterdir()} <= {"out"}
