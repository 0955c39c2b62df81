"""Figures of a sweep's summary (cdpr_drake.sweep): for every numeric
parameter, recovery time, stable fraction and failure rate against it, one
line per value of the first other grid parameter, each point the mean over
the samples that share it (Monte-Carlo draws, the remaining axes)."""

from collections import defaultdict
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np  # noqa: E402

PANELS = (
    ("recovery_time_s", "C1/C2 recovery [s]"),
    ("stable_fraction", "Π > 0, fraction of time"),
    ("failed", "failure rate"),
)


def _number(value):
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _value(row, metric):
    if metric == "failed":
        return 0.0 if row.get("status") == "ok" else 1.0
    v = row.get(metric)
    return np.nan if v is None else float(v)


def _mean(values) -> float:
    """The mean of the finite values; NaN if none (never recovered)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(values.mean()) if len(values) else np.nan


def plot_sweep(table: list, out_dir) -> list[Path]:
    """Writes sweep_<parameter>.png into out_dir; returns the paths."""
    out_dir = Path(out_dir)
    params = [k for k in (table[0] if table else {}) if k.startswith("param:")]
    numeric = [p for p in params if all(_number(r.get(p)) is not None for r in table)]
    # Per-sample draws (seed, random parameters) are not worth a figure each.
    distinct = {p: sorted({_number(r[p]) for r in table}) for p in numeric}
    numeric = [p for p in numeric if p != "param:seed" and 1 < len(distinct[p]) <= 50]
    paths = []
    out_dir.mkdir(parents=True, exist_ok=True)
    for p in numeric:
        others = [q for q in params if q != p and q != "param:seed"]
        group = others[0] if others else None
        fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
        lines = defaultdict(lambda: defaultdict(list))
        for r in table:
            label = f"{group[6:]} = {r[group]}" if group else "all"
            lines[label][_number(r[p])].append(r)
        for ax, (metric, title) in zip(axes, PANELS, strict=True):
            for label, points in lines.items():
                x = sorted(points)
                y = [_mean([_value(r, metric) for r in points[v]]) for v in x]
                ax.plot(x, y, "o-", label=label)
            ax.set_xlabel(p[6:])
            ax.set_title(title)
            ax.grid(alpha=0.3)
        if group:
            axes[0].legend(fontsize=7)
        fig.tight_layout()
        path = out_dir / f"sweep_{p[6:].replace('.', '_')}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
