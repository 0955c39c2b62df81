"""The paper's Fig. 6–9 from the run directories of E1–E6.

Each `fig*` function takes `runs`, a dict {"E1": (meta, signals), ...} (any
subset of E1–E6, in any order), and returns a matplotlib Figure; `write_all`
saves them as PNG + SVG. Each experiment has one colour throughout, close to
the paper's (E1 blue, E3 gray, E4 brown, E5 green, E6 cyan; E2, which the
paper also draws in blue, is navy here so the two can be told apart); in
Fig. 6 and 7 the runs with the TCA are dashed over the wide solid lines of
those without, so that curves which coincide (E1 and E2) both show.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from analysis.metrics import stability_offline
from cdpr_drake.simulation.metrics import pose_errors, taut_count

EXPERIMENTS = ("E1", "E2", "E3", "E4", "E5", "E6")
COLORS = {
    "E1": "tab:blue",
    "E2": "navy",
    "E3": "tab:gray",
    "E4": "tab:brown",
    "E5": "tab:green",
    "E6": "tab:cyan",
}
LABELS = {
    "E1": "E1 VS",
    "E2": "E2 VS+TCA",
    "E3": "E3 VS, 4 cm slack",
    "E4": "E4 VS+TCA, 4 cm slack",
    "E5": "E5 VS, 8 cm slack",
    "E6": "E6 VS+TCA, 8 cm slack",
}
FIG6_CABLES = (1, 2, 5, 6)
# Fig. 9's three panels: the slack levels and their experiments.
SLACK_LEVELS = (
    ("no slack", ("E1", "E2")),
    ("4 cm slack", ("E3", "E4")),
    ("8 cm slack", ("E5", "E6")),
)


def _ordered(runs: dict) -> list[str]:
    known = [e for e in EXPERIMENTS if e in runs]
    return known + sorted(e for e in runs if e not in EXPERIMENTS)


def _color(name: str):
    return COLORS.get(name, "black")


# VS alone: wide solid lines; VS+TCA: narrow dashed ones drawn over them, so
# that where a pair coincides (E1 and E2: no slack for the TCA to correct)
# both stay visible, the wide line showing through the gaps.
WITH_TCA = ("E2", "E4", "E6")


def _line_style(name: str) -> dict:
    if name in WITH_TCA:
        return dict(color=_color(name), lw=1.3, ls=(0, (4, 2)), zorder=3)
    return dict(color=_color(name), lw=2.6, zorder=2)


def _tau_t(meta: dict) -> float:
    return float(meta["scenario"]["tca"]["tau_threshold_N"])


def fig6(runs: dict):
    """Cable lengths, commanded velocities and measured tensions of C1, C2,
    C5, C6 (paper Fig. 6: rows l_i, l̇_i, τ_i)."""
    fig, axes = plt.subplots(3, 4, figsize=(16, 10), sharex=True)
    tau_t = None
    for name in _ordered(runs):
        meta, s = runs[name]
        tau_t = _tau_t(meta)
        # The paper's l̇ is the controller output: VS (eq. 8) plus TCA (eq. 11).
        l_dot = s["cable_velocity_vs"] + s["cable_velocity_tca"]
        for col, c in enumerate(FIG6_CABLES):
            kw = dict(_line_style(name), label=LABELS.get(name, name))
            axes[0, col].plot(s["t"], s["cable_length"][:, c - 1], **kw)
            axes[1, col].plot(s["t"], 100.0 * l_dot[:, c - 1], **kw)
            axes[2, col].plot(s["t"], s["tension_measured"][:, c - 1], **kw)
    for col, c in enumerate(FIG6_CABLES):
        axes[0, col].set_title(f"C{c}")
        axes[0, col].set_ylabel(f"l{c} [m]")
        axes[1, col].set_ylabel(f"l̇{c} [cm/s]")
        axes[2, col].set_ylabel(f"τ{c} measured [N]")
        if tau_t is not None:
            axes[2, col].axhline(
                tau_t, color="red", ls="--", lw=1.0, label=f"τ_t = {tau_t:g} N"
            )
        axes[2, col].set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    handles, labels = axes[2, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=7, fontsize=9)
    fig.suptitle(
        "Fig. 6: unstretched cable lengths, commanded cable velocities (VS + TCA) "
        "and measured tensions"
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    return fig


def fig7(runs: dict):
    """The tag centre's path in the image, normalised coordinates, with the
    straight segment o0 → o* (paper Fig. 7)."""
    fig, ax = plt.subplots(figsize=(7, 6))
    o0 = o_star = None
    for name in _ordered(runs):
        _, s = runs[name]
        visible = np.asarray(s["target_visible"], dtype=bool)
        o = s["image_point"][visible]
        ax.plot(o[:, 0], o[:, 1], label=LABELS.get(name), **_line_style(name))
        o0 = o[0] if len(o) else o0
        o_star = s["features_desired"][3:5]
    if o0 is not None:
        ax.plot(
            [o0[0], o_star[0]],
            [o0[1], o_star[1]],
            "k--",
            lw=1.0,
            label="straight line o0 → o*",
        )
        ax.plot(*o0, "ko", ms=6, mfc="none", label="o0")
        ax.plot(*o_star, "k*", ms=10, label="o*")
    ax.set_xlabel("x [normalised image coordinate]")
    ax.set_ylabel("y [normalised image coordinate]")
    ax.invert_yaxis()  # +y points down in the image
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 7: AprilTag centre in the image")
    return fig


# The paper's Fig. 8 in numbers (Sec. IV-B text): E1, E2, E4, E6 about
# 3 cm / 2°, E5 about 9 cm / 5°; E3 is only drawn, not quoted.
PAPER_FINAL_POSE_ERROR = {
    "E1": (0.03, 2.0),
    "E2": (0.03, 2.0),
    "E4": (0.03, 2.0),
    "E5": (0.09, 5.0),
    "E6": (0.03, 2.0),
}


def fig8(runs: dict, errors: dict | None = None):
    """Final pose-estimation errors, translation and rotation (paper Fig. 8),
    with the paper's quoted values as markers. `errors` {name: (m, deg)}
    defaults to the last samples of the runs."""
    names = _ordered(runs)
    if errors is None:
        errors = {}
        for name in names:
            s = runs[name][1]
            errors[name] = pose_errors(
                s["p_WP"][-1], s["quat_WP"][-1], s["p_WP_hat"][-1], s["quat_WP_hat"][-1]
            )
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(names))
    colors = [_color(n) for n in names]
    units = ("translation error [cm]", "rotation error [deg]")
    for k, (ax, scale, unit) in enumerate(zip(axes, (100.0, 1.0), units, strict=True)):
        ax.bar(x, [scale * errors[n][k] for n in names], color=colors, label="sim")
        paper = [
            (i, scale * PAPER_FINAL_POSE_ERROR[n][k])
            for i, n in enumerate(names)
            if n in PAPER_FINAL_POSE_ERROR
        ]
        if paper:
            px, py = zip(*paper, strict=True)
            ax.plot(px, py, "k_", ms=22, mew=2, label="paper (Sec. IV-B)")
        ax.set_xticks(x, names)
        ax.set_xlabel("experiment")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    axes[0].set_title("|p̂_WP − p_WP| at the end")
    axes[1].set_title("angle of R̂_WPᵀ R_WP at the end")
    fig.suptitle("Fig. 8: final pose-estimation error")
    fig.tight_layout()
    return fig


def fig9(runs: dict, stability: dict | None = None):
    """The number of taut cables (measured tension ≥ τ_t) and the boolean
    Stable (Π > 0, eq. 10) over time, one column per slack level (paper
    Fig. 9). `stability` {name: (min_eig, n_taut)} defaults to
    analysis.metrics.stability_offline of each run."""
    fig, axes = plt.subplots(2, 3, figsize=(15, 6), sharex=True)
    for col, (title, names) in enumerate(SLACK_LEVELS):
        ax_n, ax_s = axes[0, col], axes[1, col]
        for j, name in enumerate(n for n in names if n in runs):
            meta, s = runs[name]
            if stability is not None and name in stability:
                min_eig, n_taut = stability[name]
            else:
                min_eig, _ = stability_offline(meta, s)
                n_taut = taut_count(s["tension_measured"], _tau_t(meta))
            kw = dict(color=_color(name), where="post", label=LABELS.get(name))
            # A small offset keeps two equal curves apart.
            ax_n.step(s["t"], np.asarray(n_taut) + 0.06 * j, lw=1.5, **kw)
            ax_s.step(s["t"], (np.asarray(min_eig) > 0) + 0.04 * j, lw=1.5, **kw)
        ax_n.set_title(f"Fig. 9{'abc'[col]}: {title}")
        ax_n.set_ylabel("taut cables (τ_m ≥ τ_t)")
        ax_n.set_ylim(-0.5, 8.7)
        ax_s.set_ylabel("Stable (Π > 0)")
        ax_s.set_yticks([0, 1], ["false", "true"])
        ax_s.set_ylim(-0.2, 1.3)
        ax_s.set_xlabel("time [s]")
        for ax in (ax_n, ax_s):
            ax.grid(alpha=0.3)
            if ax.get_lines():
                ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("Fig. 9: cables in tension and the stability criterion")
    fig.tight_layout()
    return fig


def save(fig, path_without_suffix) -> list[Path]:
    """Writes `fig` as .png and .svg and closes it; returns the paths.

    Whatever backend is in use draws them: this module picks none, so that
    a notebook keeps its inline one (the command line picks Agg)."""
    paths = []
    for suffix in (".png", ".svg"):
        p = Path(path_without_suffix).with_suffix(suffix)
        fig.savefig(p, dpi=120, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def write_all(runs: dict, out_dir, stability=None, errors=None) -> list[Path]:
    """Writes fig6..fig9 (.png and .svg) into out_dir; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    paths += save(fig6(runs), out_dir / "fig6_cables")
    paths += save(fig7(runs), out_dir / "fig7_image_path")
    paths += save(fig8(runs, errors), out_dir / "fig8_pose_error")
    paths += save(fig9(runs, stability), out_dir / "fig9_stability")
    return paths
