"""The run directory: meta.json and signals.npz, written atomically.

The format is documented in the README ("The run directory"). Names are kept
stable: later features add fields rather than rename them.
"""

import contextlib
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

# The per-sample signals of a closed-loop run's signals.npz, as the README
# documents them (each has one row per sample; features_desired is extra).
RUN_SIGNALS = (
    "t",
    "cable_length",
    "cable_velocity",
    "cable_velocity_vs",
    "cable_velocity_tca",
    "tension_true",
    "tension_measured",
    "p_WP",
    "quat_WP",
    "v_WP",
    "w_WP",
    "p_WP_hat",
    "quat_WP_hat",
    "features",
    "depth",
    "theta_u_CdC",
    "image_point",
    "target_visible",
    "n_taut",
    "stability_min_eig",
)


def versions() -> dict:
    def pkg(name):
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    return {
        "python": platform.python_version(),
        "drake": pkg("drake"),
        "numpy": pkg("numpy"),
        "scipy": pkg("scipy"),
        "opencv": pkg("opencv-python-headless"),
        "cdpr_drake": pkg("cdpr_drake"),
        "git_commit": _git_commit(),
    }


def _git_commit():
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def atomic_write(path: Path, write) -> None:
    """Writes through a temporary file in the same folder, then renames, so a
    crash never leaves a truncated file. `write(f)` gets the binary file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600; run files are for sharing
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN
    return value


def write_json(path: Path, data: dict) -> None:
    text = json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n"
    atomic_write(path, lambda f: f.write(text.encode()))


def write_signals(path: Path, signals: dict) -> None:
    arrays = {k: np.asarray(v) for k, v in signals.items()}
    atomic_write(path, lambda f: np.savez_compressed(f, **arrays))


class RunDirectory:
    """One run's folder. `meta` starts as status "running" and is written at
    once, so even a run that dies early leaves a meta.json saying so."""

    def __init__(self, out: Path, experiment: str, scenario: dict, seed: int):
        self.path = Path(out)
        self.path.mkdir(parents=True, exist_ok=True)
        self.meta = {
            "experiment": experiment,
            "scenario": scenario,
            "seed": seed,
            "status": "running",
            "failure": None,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": sys.argv,
            "versions": versions(),
        }
        self.write_meta()

    def write_meta(self) -> None:
        write_json(self.path / "meta.json", self.meta)

    def write_signals(self, signals: dict) -> None:
        write_signals(self.path / "signals.npz", signals)

    def finish(self, status: str, failure: str | None = None, **fields) -> None:
        self.meta.update(fields)
        self.meta["status"] = status
        self.meta["failure"] = failure
        self.write_meta()


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that a run catches it where it
    catches Ctrl-C and keeps what it has simulated. Exit status 143."""


# The conventional exit status of a process ended by a signal: 128 + signal.
EXIT_STATUS = {"SIGINT": 130, "SIGTERM": 143}


def interrupt_signal(e: BaseException) -> str:
    """The signal behind an interrupt: "SIGTERM" for Terminated, else "SIGINT"."""
    return "SIGTERM" if isinstance(e, Terminated) else "SIGINT"


def interrupt_reason(signal_name: str) -> str:
    """meta.json's failure text of a run ended by SIGINT or SIGTERM."""
    if signal_name == "SIGTERM":
        return "terminated by SIGTERM"
    return "interrupted by the user (SIGINT)"


@contextlib.contextmanager
def sigterm_interrupts():
    """Within the block, SIGTERM raises Terminated (a KeyboardInterrupt);
    the previous handler is restored after. Does nothing off the main thread,
    where Python cannot install signal handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated("terminated by SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_ignored():
    """Within the block, SIGINT and SIGTERM are ignored: for the last writes
    of a run, so that a second Ctrl-C cannot leave meta.json saying
    "running"."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {
        s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def read_run(path: Path) -> tuple[dict, dict]:
    """(meta, signals) of a run directory."""
    path = Path(path)
    meta = json.loads((path / "meta.json").read_text())
    with np.load(path / "signals.npz") as npz:
        signals = {k: npz[k] for k in npz.files}
    return meta, signals


class Progress:
    """A one-line progress bar on a terminal; silent otherwise (logs, CI)."""

    def __init__(self, total: float, label: str, stream=None):
        self.total = total
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.start = time.perf_counter()

    def update(self, value: float) -> None:
        if not self.enabled:
            return
        frac = min(max(value / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        n = int(30 * frac)
        elapsed = time.perf_counter() - self.start
        self.stream.write(
            f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] "
            f"{value:6.2f}/{self.total:.2f} s sim, {elapsed:5.1f} s wall"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def advance(simulator, t_final: float, label: str = "simulating", chunks: int = 100):
    """AdvanceTo(t_final) in chunks, showing progress on a terminal. Returns
    the wall time of the simulation loop."""
    bar = Progress(t_final, label)
    t0 = simulator.get_context().get_time()
    start = time.perf_counter()
    try:
        for k in range(1, chunks + 1):
            t = t0 + (t_final - t0) * k / chunks
            status = simulator.AdvanceTo(t)
            bar.update(simulator.get_context().get_time())
            if status.reason() == status.ReturnReason.kReachedTerminationCondition:
                break  # a monitor ended the run (e.g. converged)
    finally:
        bar.close()
    return time.perf_counter() - start
