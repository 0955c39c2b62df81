"""TCA against the TDA-based length correction against none, on the slack
experiments: the side-by-side table of the reproduce report.

The slack experiments come in pairs that differ only in their tension
management (E3/E4: 4 cm, E5/E6: 8 cm; E3 and E5 are E4 and E6 without
TCA). So `run_comparison` runs E4 and E6 once per mode into
`out/tension_management/<mode>/<E4|E6>` ("none" is then E3/E5, "tca" E4/E6
as the paper ran them, "tda" the alternative), and `comparison_section`
reads those run directories back into a Markdown table. Every number comes
from the runs (their metrics, cdpr_drake.simulation.metrics); nothing is
hard-coded.
"""

from pathlib import Path

from analysis.metrics import stability_offline
from cdpr_drake.common.files import write_json
from cdpr_drake.simulation.metrics import metrics_from_signals
from cdpr_drake.simulation.run_dir import has_signals, read_run

MODES = ("none", "tca", "tda")
PAIRS = (("E4", "E3", "4 cm"), ("E6", "E5", "8 cm"))  # (run, its "none" twin)
FOLDER = "tension_management"


def mode_overrides(mode: str) -> list[str]:
    """The overrides that give `mode` on an experiment with TCA."""
    from cdpr_drake.model.scenario import tension_management_overrides

    return tension_management_overrides(mode)


def run_comparison(out, overrides=(), jobs=None) -> dict:
    """Runs E4 and E6 under each mode. Returns {mode: {name: meta}}."""
    from analysis.runs import run_all

    names = tuple(name for name, _, _ in PAIRS)
    return {
        mode: run_all(
            Path(out) / FOLDER / mode,
            names,
            list(overrides) + mode_overrides(mode),
            jobs,
        )
        for mode in MODES
    }


def comparison_metrics(out) -> dict:
    """{mode: {name: metrics + status}} of the runs under out/tension_management
    that exist."""
    table = {}
    for mode in MODES:
        for name, _, _ in PAIRS:
            run_dir = Path(out) / FOLDER / mode / name
            if not has_signals(run_dir):
                continue
            meta, s = read_run(run_dir)
            m = metrics_from_signals(meta, s, stability_offline(meta, s))
            m["status"] = meta.get("status")
            m["failure"] = meta.get("failure")
            table.setdefault(mode, {})[name] = m
    return table


def _recovery(m):
    r = m["slack_recovery_time_s"]
    times = [r.get(c) for c in ("C1", "C2") if c in r]
    if not times:
        return "no slack"
    return "never" if None in times else f"{max(times):.2f}"


ROWS = (
    ("C1/C2 recovery, last of the two [s]", _recovery),
    ("Π > 0, fraction of time", lambda m: f"{m['stable_fraction']:.3f}"),
    (
        "Π > 0 lost, total [s]",
        lambda m: f"{sum(b - a for a, b in m['unstable_intervals']):.2f}",
    ),
    ("min taut cables", lambda m: str(m["min_taut_cables"])),
    ("final pose error [cm]", lambda m: f"{100 * m['final_pose_error_m']:.1f}"),
    ("final pose error [deg]", lambda m: f"{m['final_pose_error_deg']:.1f}"),
    (
        "peak tension [N] (cable)",
        lambda m: f"{m['peak_tension_N']:.1f} (C{m['peak_tension_cable']})",
    ),
    ("converged at [s]", lambda m: _time(m["time_to_converge_s"])),
    ("run status", lambda m: m["status"] or "?"),
)


def _time(value) -> str:
    return "never" if value is None else f"{value:.2f}"


def comparison_section(out) -> str:
    """The report's Markdown section, or "" if no comparison was run."""
    table = comparison_metrics(out)
    if not table:
        return ""
    write_json(Path(out) / FOLDER / "summary.json", table)
    columns = [
        (mode, name, f"{slack}: {mode}" + (f" (= {twin})" if mode == "none" else ""))
        for name, twin, slack in PAIRS
        for mode in MODES
        if name in table.get(mode, {})
    ]
    lines = [
        "",
        "## Tension management side by side: TCA, TDA, none",
        "",
        "E4 and E6 run once per tension management (`--tension-management`): "
        '"none" is E3 / E5, "tca" is eq. 11 as in the paper, "tda" the '
        "Kraus-style correction δl̇ = −k (τ_d − τ_m) towards the TDA's tensions "
        "at the estimated pose (cdpr_drake.tda). Runs in "
        f"`{FOLDER}/<mode>/<E4|E6>`; peak tension is the true one.",
        "",
        "| metric | " + " | ".join(label for _, _, label in columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    for label, cell in ROWS:
        cells = [cell(table[mode][name]) for mode, name, _ in columns]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    failures = [
        f"{name} {mode}: {table[mode][name]['failure']}"
        for mode, name, _ in columns
        if table[mode][name]["failure"]
    ]
    if failures:
        lines += ["", "Failures: " + "; ".join(failures) + "."]
    return "\n".join(lines) + "\n"
