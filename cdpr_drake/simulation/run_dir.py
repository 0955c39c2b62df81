"""The run directory: meta.json and signals.npz, written atomically, and
the chunks of a run that is still going (or was killed).

The format is documented in the README ("The run directory"). Names are kept
stable: later features add fields rather than rename them.

A run directory has one owner: `RunDirectory` takes an exclusive lock
(fcntl.flock on DIR/.lock, which holds the owner's pid and host) for as long
as the run writes, and refuses a directory whose lock another process holds
(ConfigError, naming its pid). A reused run directory keeps nothing of the
run before: once locked it is emptied, its .lock aside. A folder that is
neither empty nor a run directory (no meta.json) is refused, so that a
mistyped --out never empties a folder of other files.

While the run goes, meta.json says "running" and holds the pid, the host
and a heartbeat (the wall time of the last chunk, with the simulated time
and the samples then on disk), and the signals are streamed to
DIR/signals/ in chunks (systems.streamlog's format). At the end signals.npz
is written whole and the chunks are dropped; a tracking run keeps its
chunks instead of a signals.npz. `read_run` reads either; `describe_run`
(`cdpr-drake show`) tells a killed run from a running one.
"""

import contextlib
import fcntl
import json
import math
import os
import platform
import shutil
import socket
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import atomic_write, write_json
from cdpr_drake.systems.streamlog import chunk_samples, read_chunks

# The lock file of a run directory, and where its chunks go.
LOCK_FILE = ".lock"
SIGNALS_DIR = "signals"
# A "running" run of another host whose heartbeat is older than this is
# reported killed: the heartbeat beats about once a second in the loop, but
# building a diagram can take a few tens of seconds.
STALE_HEARTBEAT_S = 120.0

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


def write_signals(path: Path, signals: dict) -> None:
    arrays = {k: np.asarray(v) for k, v in signals.items()}
    atomic_write(path, lambda f: np.savez_compressed(f, **arrays))


def _plain(value):
    """`value` as JSON takes it: numpy arrays and scalars as lists and
    numbers, a non-finite float as None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _write_unsynced(path: Path, text: str) -> None:
    """A temporary file renamed over `path`, without fsync: the heartbeat's
    meta.json, rewritten about once a second (the last write fsyncs)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _lock_holder(lock_file) -> str:
    """ "pid N on HOST" from a lock file's text, or "another process"."""
    try:
        pid, host = Path(lock_file).read_text().split()[:2]
        return f"pid {int(pid)} on {host}"
    except (OSError, ValueError):
        return "another process"


def _empty(path: Path) -> None:
    """Removes everything in `path` but its lock file."""
    for entry in path.iterdir():
        if entry.name == LOCK_FILE:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _others(path: Path) -> list[str]:
    return [e.name for e in path.iterdir() if e.name != LOCK_FILE]


def claim(path: Path):
    """Makes the run directory `path` if need be, takes its lock and empties
    it; returns the open lock file (closing it releases the lock). Refuses
    (ConfigError) a path that is a file, a folder that is neither empty nor
    a run directory, and a run directory another process holds."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"run directory {path}: expected a folder, got a file")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(
            f"run directory {path}: cannot be made ({e.strerror})"
        ) from None

    def refuse_foreign():
        others = _others(path)
        if others and not (path / "meta.json").is_file():
            raise ConfigError(
                f"run directory {path}: expected an empty folder or a run "
                f"directory (with meta.json), got a folder of {len(others)} other "
                "entries; nothing was changed, choose another --out"
            )

    refuse_foreign()  # before a lock file is made in a folder of others
    lock_file = path / LOCK_FILE
    f = open(lock_file, "a+")  # held open: closing it releases the lock
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ConfigError(
            f"run directory {path}: another run ({_lock_holder(lock_file)}) is "
            "writing there; wait for it to end or choose another --out"
        ) from None
    try:
        refuse_foreign()
        _empty(path)
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()} {socket.gethostname()}\n")
        f.flush()
    except BaseException:
        f.close()
        raise
    return f


class RunDirectory:
    """One run's folder, owned by this process until `release` (see the
    module's docstring): locked, emptied, then `meta` starts as status
    "running", with the pid and the host, and is written at once, so even
    a run that dies early leaves a meta.json saying so."""

    def __init__(self, out: Path, experiment: str, scenario: dict, seed: int):
        self.path = Path(out)
        self._lock = claim(self.path)
        self.meta = {
            "experiment": experiment,
            "scenario": scenario,
            "seed": seed,
            "status": "running",
            "failure": None,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": sys.argv,
            "versions": versions(),
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "heartbeat": time.time(),
        }
        self._plain_meta = None
        self.write_meta()

    @property
    def signals_dir(self) -> Path:
        """Where the signals are streamed in chunks while the run goes."""
        return self.path / SIGNALS_DIR

    def write_meta(self) -> None:
        write_json(self.path / "meta.json", self.meta)
        self._plain_meta = None  # meta may have changed: heartbeat redoes it

    def heartbeat(self, sim_time_s: float, samples: int) -> None:
        """Notes in meta.json (without fsync) that the run is alive: the wall
        time now, the simulated time reached and the samples on disk."""
        beat = dict(
            heartbeat=time.time(), sim_time_s=float(sim_time_s), samples=int(samples)
        )
        self.meta.update(beat)
        if self._plain_meta is None:  # the JSON form, made once a run
            self._plain_meta = _plain(self.meta)
        self._plain_meta.update(beat)
        _write_unsynced(self.path / "meta.json", json.dumps(self._plain_meta))

    def write_signals(self, signals: dict) -> None:
        """Writes signals.npz whole, then drops the chunks it supersedes."""
        write_signals(self.path / "signals.npz", signals)
        shutil.rmtree(self.signals_dir, ignore_errors=True)

    def finish(self, status: str, failure: str | None = None, **fields) -> None:
        self.meta.update(fields)
        self.meta["status"] = status
        self.meta["failure"] = failure
        self.meta["heartbeat"] = time.time()
        self.write_meta()

    def release(self) -> None:
        """Releases the directory's lock (once the run has written all)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None


def has_signals(path: Path) -> bool:
    """Whether a run directory has signals: signals.npz, or chunks (a
    tracking run, or a run killed before its end)."""
    path = Path(path)
    return (path / "signals.npz").is_file() or (
        path / SIGNALS_DIR / "chunk_00000.npz"
    ).is_file()


def read_signals(path: Path) -> dict:
    """The signals of a run directory: signals.npz if there is one, else its
    chunks concatenated (streamlog.read_chunks)."""
    path = Path(path)
    if (path / "signals.npz").is_file():
        with np.load(path / "signals.npz") as npz:
            return {k: npz[k] for k in npz.files}
    signals = read_chunks(path / SIGNALS_DIR)
    if not signals:
        raise FileNotFoundError(f"{path}: no signals.npz and no signals/ chunks")
    return signals


def read_run(path: Path) -> tuple[dict, dict]:
    """(meta, signals) of a run directory, whole or killed (`read_signals`)."""
    path = Path(path)
    meta = json.loads((path / "meta.json").read_text())
    return meta, read_signals(path)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def _lock_held(path: Path) -> bool:
    """Whether a process holds the run directory's lock (a test that takes
    and gives back a shared lock at once)."""
    try:
        f = open(path / LOCK_FILE)
    except OSError:
        return False
    with contextlib.closing(f):
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        return False


def run_status(path: Path, meta: dict) -> tuple[str, str | None]:
    """(status, why) of a run: meta.json's status, except that a "running"
    run is "killed" when its process is gone (this host: its pid is not
    alive, or no longer holds the lock) or, on another host, when its
    heartbeat is older than STALE_HEARTBEAT_S."""
    status = meta.get("status", "unknown")
    if status != "running":
        return status, meta.get("failure")
    pid, host = meta.get("pid"), meta.get("host")
    if pid is None or host is None:
        return "killed", "meta.json says running, but names no process"
    if host == socket.gethostname():
        if _pid_alive(int(pid)) and _lock_held(Path(path)):
            return "running", None
        return "killed", f"its process {pid} on {host} is gone"
    age = time.time() - float(meta.get("heartbeat") or 0.0)
    if age > STALE_HEARTBEAT_S:
        return "killed", f"no heartbeat from {host} for {age:.0f} s"
    return "running", None


def _listing(path: Path) -> list[str]:
    """The run directory's files (hidden ones aside), a folder as NAME/ with
    its count of files."""
    files = []
    for entry in sorted(path.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            n = sum(1 for e in entry.iterdir() if not e.name.startswith("."))
            files.append(f"{entry.name}/ ({n} files)")
        else:
            files.append(entry.name)
    return files


def describe_run(path: Path) -> dict:
    """What `cdpr-drake show` tells of a run directory: status (ok, failed,
    interrupted, running or killed, `run_status`) and why, the experiment,
    the simulated time reached, the samples on disk, pid, host, heartbeat
    and the file list. Refuses (ConfigError) a folder without meta.json."""
    path = Path(path)
    try:
        meta = json.loads((path / "meta.json").read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: expected a run directory, with meta.json") from None
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path}/meta.json: cannot be read ({e})") from None
    if not isinstance(meta, dict):
        raise ConfigError(f"{path}/meta.json: expected a JSON object")
    status, why = run_status(path, meta)
    if (path / "signals.npz").is_file():
        try:
            with np.load(path / "signals.npz") as npz:
                samples = len(npz["t"])
        except (OSError, ValueError, KeyError, EOFError):
            samples = 0
    else:
        samples = chunk_samples(path / SIGNALS_DIR)
    return {
        "path": str(path),
        "status": status,
        "failure": why,
        "experiment": meta.get("experiment"),
        "sim_time_s": float(meta.get("sim_time_s") or 0.0),
        "samples": samples,
        "wall_time_s": meta.get("wall_time_s"),
        "pid": meta.get("pid"),
        "host": meta.get("host"),
        "heartbeat": meta.get("heartbeat"),
        "files": _listing(path),
    }
