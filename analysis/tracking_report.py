"""The per-lap figure of tracking runs (paper Sec. IV-D): per lap, the
minimum tension, the number of slack cables, the pose-estimation error and
the tracking error, one line per run (e.g. VS and VS + TCA)."""

import json
from pathlib import Path

import matplotlib.pyplot as plt


def read_laps(run_dir) -> list[dict]:
    """The laps of a run directory (laps.json), complete and partial."""
    path = Path(run_dir) / "laps.json"
    if not path.exists():
        return []
    return json.loads(path.read_text())["laps"]


def _label(run_dir) -> str:
    path = Path(run_dir) / "metrics.json"
    if not path.exists():
        return Path(run_dir).name
    m = json.loads(path.read_text())
    name = "VS + TCA" if m.get("tca_enabled") else "VS"
    if not m.get("fixed_tag", True):
        name += ", no known tag"
    if m.get("failure_lap"):
        end = f"failed in lap {m['failure_lap']}"
    elif m.get("status") == "interrupted":
        end = f"stopped after {m['laps_completed']} laps, no failure"
    else:
        end = f"{m['laps_completed']} laps, no failure"
    return f"{name}: {end}"


PANELS = (
    ("min_tension_N", "min tension (N)"),
    ("max_slack_cables", "cables below τ_t (max)"),
    ("pose_error_max_m", "pose-estimation error (max, m)"),
    ("tracking_error_mean_px", "tracking error (mean, px)"),
)


def plot_laps(run_dirs, out, tau_threshold_N: float = 1.0) -> Path:
    """Writes the 4-panel per-lap figure of the runs to `out` (PNG)."""
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for run_dir in run_dirs:
        laps = read_laps(run_dir)
        x = [lap["lap"] + 1 for lap in laps]
        label = _label(run_dir)
        for ax, (key, _) in zip(axes, PANELS, strict=True):
            y = [lap[key] if lap[key] is not None else float("nan") for lap in laps]
            ax.plot(x, y, ".-", label=label, drawstyle="steps-mid")
    axes[0].axhline(tau_threshold_N, color="k", lw=0.8, ls="--", label="τ_t")
    for ax, (_, ylabel) in zip(axes, PANELS, strict=True):
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("lap")
    fig.suptitle("Tracking a mobile robot: per-lap statistics")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


__all__ = ["plot_laps", "read_laps"]
