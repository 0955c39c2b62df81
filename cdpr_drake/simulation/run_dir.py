"""The run directory: meta.json and signals.npz, written atomically.

The format is documented in the README ("The run directory"). Names are kept
stable: later features add fields rather than rename them.
"""

import json
import platform
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from cdpr_drake.common.files import atomic_write, write_json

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


def read_run(path: Path) -> tuple[dict, dict]:
    """(meta, signals) of a run directory."""
    path = Path(path)
    meta = json.loads((path / "meta.json").read_text())
    with np.load(path / "signals.npz") as npz:
        signals = {k: npz[k] for k in npz.files}
    return meta, signals
