"""Figures from run directories. Every figure has labels, units and legends,
and is written as PNG and SVG next to the run's logs."""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np  # noqa: E402

from cdpr_drake.simulation.run_dir import read_run


def save(fig, path_without_suffix: Path) -> list[Path]:
    paths = []
    for suffix in (".png", ".svg"):
        p = Path(path_without_suffix).with_suffix(suffix)
        fig.savefig(p, dpi=120, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def plot_plant_demo(run_dir: Path) -> list[Path]:
    """Unstretched lengths, tensions and platform position of a plant demo."""
    meta, s = read_run(run_dir)
    t = s["t"]
    m = s["cable_length"].shape[1]
    colors = plt.cm.tab10(np.arange(m))
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax = axes[0]
    for i in range(m):
        ax.plot(
            t,
            s["cable_length"][:, i] - s["cable_length"][0, i],
            color=colors[i],
            label=f"C{i + 1}",
        )
    ax.set_ylabel("l − l(0) [m]")
    ax.set_title("Unstretched cable lengths (winch output)")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax = axes[1]
    for i in range(m):
        ax.plot(t, s["tension_true"][:, i], color=colors[i], label=f"C{i + 1}")
    ax.set_ylabel("tension [N]")
    ax.set_title("True cable tensions (0 N = slack)")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax = axes[2]
    p0 = s["p_WP"][0]
    for k, name in enumerate("xyz"):
        ax.plot(t, 1e3 * (s["p_WP"][:, k] - p0[k]), label=f"{name}")
    ax.set_ylabel("p_WP − p_WP(0) [mm]")
    ax.set_xlabel("time [s]")
    ax.set_title("Platform position")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5))
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Plant demo, robot {meta['robot'].get('name', '')}")
    return save(fig, Path(run_dir) / "plant_demo")
