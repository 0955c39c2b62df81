"""`run`, `tracking` and `plant-demo` end the same way, through the one run
harness: an interrupt in the loop (SIGINT, SIGTERM) or before it, and a
failure, give the same exit status, the same meta.json fields and the same
line on stdout, and keep the signals logged so far.

The commands run in this process (cli.main). The signals are real: a patched
progress bar sends them at the end of the loop's first slice, or a patched
Simulator constructor while the run is being built; a failure is injected in
the same place, and real monitor failures are made by the scenario."""

import json
import os
import signal
import threading

import numpy as np
import pytest

import cdpr_drake.simulation.closed_loop
import cdpr_drake.simulation.plant_demo
import cdpr_drake.simulation.tracking
from cdpr_drake.cli import main
from cdpr_drake.simulation import harness
from cdpr_drake.simulation.run_dir import read_run
from cdpr_drake.systems.streamlog import read_chunks

# The command line of each command, without --out; a second of simulated
# time at most, no figures.
COMMANDS = {
    "run": ["run", "E4", "--no-record", "--duration", "1"],
    "tracking": ["tracking", "--duration", "1", "--no-plot"],
    "plant-demo": ["plant-demo", "--duration", "1", "--no-plot", "--no-record"],
}
NAMES = {"run": "E4", "tracking": "tracking", "plant-demo": "plant-demo"}
MODULES = {
    "run": cdpr_drake.simulation.closed_loop,
    "tracking": cdpr_drake.simulation.tracking,
    "plant-demo": cdpr_drake.simulation.plant_demo,
}
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}

pytestmark = pytest.mark.skipif(
    threading.current_thread() is not threading.main_thread(),
    reason="signals need the main thread",
)


@pytest.fixture(autouse=True)
def default_sigint():
    """Ctrl-C raises KeyboardInterrupt here, even where the test process was
    started with SIGINT ignored (a background shell does that)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _main(command, out, capsys, extra=()):
    status = main([*COMMANDS[command], *extra, "--out", str(out)])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    lines = captured.out.strip().splitlines()
    assert len(lines) == 1, captured.out
    return status, lines[0]


def _signals(command, out):
    if command == "tracking":
        return read_chunks(out / "signals")
    return read_run(out)[1]


def _at_first_slice(monkeypatch, action):
    """`action()` when the progress bar is first updated: at the end of the
    simulation loop's first slice."""
    calls = []

    def update(self, value):
        if not calls:
            calls.append(value)
            action()

    monkeypatch.setattr(harness.Progress, "update", update)
    return calls


@pytest.mark.parametrize("name", list(SIGNALS))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_interrupt_in_the_loop(tmp_path, monkeypatch, capsys, command, name):
    calls = _at_first_slice(monkeypatch, lambda: os.kill(os.getpid(), SIGNALS[name]))
    sigterm = signal.getsignal(signal.SIGTERM)
    status, line = _main(command, tmp_path, capsys)
    assert calls
    assert status == harness.EXIT_STATUS[name]
    reason = harness.interrupt_reason(name)
    assert line.startswith(f"{NAMES[command]}: interrupted ({reason}), ")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["signal"] == name
    assert meta["failure"] == reason
    assert 0.0 < meta["sim_time_s"] < 1.0
    assert meta["num_derivative_evaluations"] > 0
    t = _signals(command, tmp_path)["t"]
    assert len(t) >= 1 and t[0] == 0.0 and t[-1] <= meta["sim_time_s"] + 1e-9
    assert meta["samples"] == len(t)
    # signals.npz supersedes the chunks of a run that was not killed.
    assert (tmp_path / "signals").is_dir() == (command == "tracking")
    # The handlers are back as they were.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) == sigterm


@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_interrupt_before_the_loop(tmp_path, monkeypatch, capsys, command):
    module = MODULES[command]
    real = module.Simulator

    def interrupting(diagram):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(diagram)

    monkeypatch.setattr(module, "Simulator", interrupting)
    status, line = _main(command, tmp_path, capsys)
    assert status == 143
    assert line.startswith(f"{NAMES[command]}: interrupted (terminated by SIGTERM")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["signal"] == "SIGTERM"
    assert meta["failure"] == "terminated by SIGTERM, before the simulation loop"
    assert meta["sim_time_s"] == 0.0
    assert not (tmp_path / "signals.npz").exists()


@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_exception_in_the_loop(tmp_path, monkeypatch, capsys, command):
    def fail():
        raise RuntimeError("an injected\nfailure")

    _at_first_slice(monkeypatch, fail)
    status, line = _main(command, tmp_path, capsys)
    assert status == 1
    assert line.startswith(f"{NAMES[command]}: failed (an injected failure), ")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "failed" and meta["failure"] == "an injected failure"
    assert "RuntimeError" in meta["error"] and "signal" not in meta
    assert len(_signals(command, tmp_path)["t"]) >= 1


@pytest.mark.parametrize(
    "command, overrides, reason",
    [
        ("run", ["end.max_speed_m_per_s=0.0001"], "the platform is unstable"),
        ("tracking", ["tension_limit_N=5"], "tension limit"),
    ],
)
def test_a_monitor_failure(tmp_path, capsys, command, overrides, reason):
    extra = [a for o in overrides for a in ("--set", o)]
    status, line = _main(command, tmp_path, capsys, extra)
    assert status == 1
    assert line.startswith(f"{NAMES[command]}: failed ({reason}")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "failed" and meta["failure"].startswith(reason)
    assert "error" not in meta  # a monitor's failure is not a crash
    t = _signals(command, tmp_path)["t"]
    assert len(t) >= 1 and np.all(np.diff(t) > 0)
