"""Reproduce the paper's experiments E1–E6 (Zake et al. 2021, Sec. IV-B/C)
and compare the simulation with what the paper measured (docs/notes.md, section 5).

`reproduce(out)` runs E1–E6 in parallel over the cores (closed_loop.run,
geometric camera by default, no Meshcat recording unless record), then
writes into `out`:

    E1/ … E6/      run directories (meta.json, signals.npz, metrics.json;
                   recording.html with record)
    figures/       Fig. 6–9 as PNG and SVG (analysis.figures)
    summary.json   {"E1": {metrics…}, …}
    report.md      the simulation's numbers beside the paper's, one verdict
                   (PASS / DIFFERS) per row, computed from the data

The paper's findings are data (`FINDINGS`): each row names what the paper
says, how the simulation's number is read from the runs, and the band that
counts as agreeing. The bands are set from the paper's wording, not from the
simulation's results: "about X" is X/2 to 2X, an ordering is an ordering.
"""

import time
from pathlib import Path

import numpy as np

from analysis import figures
from analysis.metrics import stability_offline
from analysis.runs import run_all, scenario_overrides
from cdpr_drake.common.files import write_json
from cdpr_drake.simulation.metrics import metrics_from_signals
from cdpr_drake.simulation.run_dir import has_signals, read_run

EXPERIMENTS = figures.EXPERIMENTS
SLACK_CABLES = (1, 2)  # lengthened at the initial pose (Sec. IV-B)
WITH_TCA = ("E2", "E4", "E6")  # the others are VS alone
TRANSFER_CABLES = (5, 6)  # where the slack goes in E3/E5 (Fig. 6c, 6d)


# --- the paper's findings as data ---------------------------------------------------


def _about(x: float) -> tuple[float, float]:
    """The band of "about x": x/2 to 2x."""
    return (0.5 * x, 2.0 * x)


def fmt_value(value, unit="", digits=2) -> str:
    """A finding's number in words: "never" for None, yes/no, or value
    with `digits` decimals and its unit."""
    if value is None:
        return "never"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return f"{value}{unit}"
    return f"{value:.{digits}f}{unit}"


class Evidence:
    """What the findings read from the runs: metrics plus a few time series
    facts (which cables are slack at the end, when ≥ 3 cables are slack)."""

    def __init__(self, runs: dict, summary: dict, stability: dict):
        self.runs, self.summary, self.stability = runs, summary, stability

    def has(self, *names) -> bool:
        return all(n in self.summary for n in names)

    def m(self, name: str, field: str):
        return self.summary[name][field]

    def recovery(self, name: str):
        """When the last of C1, C2 is taut for good (None if one never is)."""
        times = [
            self.m(name, "slack_recovery_time_s").get(f"C{c}") for c in SLACK_CABLES
        ]
        return None if None in times else max(times)

    def slack_at_end(self, name: str) -> set:
        meta, s = self.runs[name]
        tau_t = meta["scenario"]["tca"]["tau_threshold_N"]
        return {i + 1 for i in np.nonzero(~(s["tension_measured"][-1] >= tau_t))[0]}

    def unstable_time(self, name: str) -> float:
        return float(sum(b - a for a, b in self.m(name, "unstable_intervals")))

    def first_unstable(self, name: str):
        intervals = self.m(name, "unstable_intervals")
        return intervals[0][0] if intervals else None

    def first_slack(self, name: str, count: int):
        """The first time at least `count` cables are below τ_t."""
        meta, s = self.runs[name]
        n_slack = s["tension_measured"].shape[1] - self.stability[name][1]
        k = np.nonzero(n_slack >= count)[0]
        return float(s["t"][k[0]]) if len(k) else None

    def unstable_underactuated(self, name: str):
        """The fraction of the unstable samples with fewer than 6 taut
        cables (rank A < 6: Sec. III's explanation of a loss of Π > 0)."""
        min_eig, n_taut = self.stability[name]
        bad = np.asarray(min_eig) <= 0
        return float(np.mean(np.asarray(n_taut)[bad] < 6)) if bad.any() else None

    def length_gap(self, name: str, reference: str, cables) -> float:
        """max over `cables` of |l_i(end) − l_i(end) of reference| (m)."""
        a = self.runs[name][1]["cable_length"][-1]
        b = self.runs[reference][1]["cable_length"][-1]
        return float(max(abs(a[c - 1] - b[c - 1]) for c in cables))


def in_band(value, band) -> bool:
    """Whether value (None: no) lies in the closed band (lo, hi)."""
    return value is not None and band[0] <= value <= band[1]


def _finding(section, paper, needs, measure, verdict, why=""):
    return dict(
        section=section,
        paper=paper,
        needs=needs,
        measure=measure,
        verdict=verdict,
        why=why,
    )


def _pose_error_why(ev, name: str) -> str:
    """Why a final pose error differs from the paper's 3 cm / 2°."""
    low, high = _about(0.03), _about(2.0)
    err_m = ev.m(name, "final_pose_error_m")
    err_deg = ev.m(name, "final_pose_error_deg")
    reasons = []
    if err_m < low[0] or err_deg < high[0]:
        reasons.append(
            "smaller than the paper's: the simulated estimate drifts only through "
            "the sampled model errors (mm on the points, 0.5° on the mount), the "
            "cable stretch and slack; we think the real robot's 3 cm also holds "
            "what the model leaves out (pulley radius, cable mass, winch "
            "calibration)"
        )
    if err_m > low[1] or err_deg > high[1]:
        reasons.append(
            "larger than the paper's: the estimate integrates the commanded twist, "
            "and while C1/C2 (and at times C5/C6) are slack the platform does not "
            "follow it; this run spends longer underactuated "
            f"({ev.unstable_time(name):.2f} s with Π ≤ 0) than the paper's (none)"
        )
    return "; ".join(reasons)


FINDINGS = [
    _finding(
        "Fig. 6 (E4)",
        "TCA recovers C1/C2 at about 0.8 s",
        ("E4",),
        lambda ev: fmt_value(ev.recovery("E4"), " s"),
        lambda ev: in_band(ev.recovery("E4"), _about(0.8)),
        "the paper reads the time the tensions start to rise; this is the time "
        "the last of C1/C2 stays above τ_t for good",
    ),
    _finding(
        "Fig. 6 (E6)",
        "E6 recovers at about 1.5 s",
        ("E6",),
        lambda ev: fmt_value(ev.recovery("E6"), " s"),
        lambda ev: in_band(ev.recovery("E6"), _about(1.5)),
    ),
    _finding(
        "Fig. 6",
        "E6 takes about twice as long as E4 (ratio 1.5-2.5)",
        ("E4", "E6"),
        lambda ev: fmt_value(
            ev.recovery("E6") / ev.recovery("E4")
            if ev.recovery("E4") and ev.recovery("E6")
            else None
        ),
        lambda ev: (
            bool(ev.recovery("E4"))
            and in_band(ev.recovery("E6") / ev.recovery("E4"), (1.5, 2.5))
        ),
        "TCA's rate is k_c (τ_t − τ_m), and τ_m of a slack cable is near 0, so "
        "twice the slack takes twice as long only if the VS part of l̇1, l̇2 "
        "is the same; C1 is already shortening fast in both",
    ),
    _finding(
        "Fig. 6c-d",
        "after recovery, C5/C6 lengths of E4 and E6 match E2 (< 5 mm at the end)",
        ("E2", "E4", "E6"),
        lambda ev: fmt_value(
            1e3 * max(ev.length_gap(e, "E2", TRANSFER_CABLES) for e in ("E4", "E6")),
            " mm",
            1,
        ),
        lambda ev: (
            max(ev.length_gap(e, "E2", TRANSFER_CABLES) for e in ("E4", "E6")) < 0.005
        ),
    ),
    *(
        _finding(
            f"Fig. 6 ({e})",
            f"without TCA the slack moves from C1/C2 to C5/C6 by the end ({e})",
            (e,),
            lambda ev, e=e: (
                "slack at end: "
                + (", ".join(f"C{c}" for c in sorted(ev.slack_at_end(e))) or "none")
            ),
            lambda ev, e=e: (
                ev.slack_at_end(e) >= set(TRANSFER_CABLES)
                and not ev.slack_at_end(e) & set(SLACK_CABLES)
            ),
        )
        for e in ("E3", "E5")
    ),
    *(
        _finding(
            f"Fig. 6, 9 ({e})",
            f"at times 3 or 4 cables are below τ_t ({e})",
            (e,),
            lambda ev, e=e: f"max {ev.m(e, 'max_slack_cables')} slack",
            lambda ev, e=e: 3 <= ev.m(e, "max_slack_cables") <= 4,
        )
        for e in ("E3", "E5")
    ),
    _finding(
        "Fig. 9b",
        "E3: three cables slack from about 2.5 s",
        ("E3",),
        lambda ev: fmt_value(ev.first_slack("E3", 3), " s"),
        lambda ev: in_band(ev.first_slack("E3", 3), _about(2.5)),
        "here the first ≥ 3-slack instant is the start transient: the step in "
        "the commanded l̇ at t = 0 (C5/C6 lengthen at about 13 cm/s) unloads "
        "C5/C6 for a few frames while C1/C2 are still slack",
    ),
    _finding(
        "Fig. 9b",
        "E3 loses Π > 0 from about 3.2 s",
        ("E3",),
        lambda ev: fmt_value(ev.first_unstable("E3"), " s"),
        lambda ev: in_band(ev.first_unstable("E3"), _about(3.2)),
        "the loss starts with the start transient (≥ 3 slack, rank A < 6) and "
        "lasts while C1/C2 and C5/C6 are slack together; the paper's robot "
        "kept C5/C6 taut until about 2.5 s",
    ),
    _finding(
        "Fig. 9b-c",
        "E5 loses Π > 0 for longer than E3",
        ("E3", "E5"),
        lambda ev: f"{ev.unstable_time('E5'):.2f} s vs {ev.unstable_time('E3'):.2f} s",
        lambda ev: ev.unstable_time("E5") > ev.unstable_time("E3") > 0,
    ),
    _finding(
        "Fig. 9a",
        "no slack: at least 7 cables taut all along (E1, E2)",
        ("E1", "E2"),
        lambda ev: (
            f"min {ev.m('E1', 'min_taut_cables')} / "
            f"{ev.m('E2', 'min_taut_cables')} taut"
        ),
        lambda ev: min(ev.m(e, "min_taut_cables") for e in ("E1", "E2")) >= 7,
    ),
]

for _name in ("E1", "E2", "E4", "E6"):
    FINDINGS.append(
        _finding(
            f"Fig. 9 ({_name})",
            f"{_name}: Π > 0 throughout",
            (_name,),
            lambda ev, n=_name: (
                f"stable {100 * ev.m(n, 'stable_fraction'):.1f} % of the time"
                + (
                    f", first lost at {ev.first_unstable(n):.2f} s"
                    if ev.first_unstable(n) is not None
                    else ""
                )
            ),
            lambda ev, n=_name: ev.m(n, "stable_fraction") == 1.0,
            ""
            if _name in ("E1", "E2")
            else "in the default runs, at 0.12-0.2 s C5/C6 (commanded to lengthen "
            "at about 13 cm/s from t = 0) drop below τ_t while C1/C2 are still "
            "slack, leaving 4 taut cables (rank A < 6); near recovery the taut "
            "six-cable set can be near-singular (E4 at 0.84-1.2 s: {2,3,4,6,7,8}, "
            "cond(A) 300-1000) and the pose-estimation error makes Π indefinite. "
            "a first check of this model saw the same; the paper reports no loss, "
            "and the paper does not say enough about its start to tell why",
        )
    )

FINDINGS += [
    _finding(
        "Fig. 9",
        "Π > 0 is lost only when the platform is underactuated (< 6 taut)",
        ("E3", "E5"),
        lambda ev: (
            ", ".join(
                f"{e}: {100 * ev.unstable_underactuated(e):.0f} %"
                for e in EXPERIMENTS
                if e in ev.summary and ev.unstable_underactuated(e) is not None
            )
            + " of the unstable samples"
        ),
        lambda ev: all(
            ev.unstable_underactuated(e) in (None, 1.0)
            for e in EXPERIMENTS
            if e in ev.summary
        ),
        "some losses happen with exactly 6 taut cables: A is then square, and "
        "near-singular six-cable sets amplify the estimation error",
    ),
]

for _name in ("E1", "E2", "E4", "E6"):
    FINDINGS.append(
        _finding(
            f"Fig. 8 ({_name})",
            f"{_name}: final pose error about 3 cm / 2°",
            (_name,),
            lambda ev, n=_name: (
                f"{100 * ev.m(n, 'final_pose_error_m'):.1f} cm / "
                f"{ev.m(n, 'final_pose_error_deg'):.1f}°"
            ),
            lambda ev, n=_name: (
                in_band(ev.m(n, "final_pose_error_m"), _about(0.03))
                and in_band(ev.m(n, "final_pose_error_deg"), _about(2.0))
            ),
            lambda ev, n=_name: _pose_error_why(ev, n),
        )
    )

FINDINGS += [
    _finding(
        "Fig. 8 (E5)",
        "E5: final pose error about 9 cm / 5°",
        ("E5",),
        lambda ev: (
            f"{100 * ev.m('E5', 'final_pose_error_m'):.1f} cm / "
            f"{ev.m('E5', 'final_pose_error_deg'):.1f}°"
        ),
        lambda ev: (
            in_band(ev.m("E5", "final_pose_error_m"), _about(0.09))
            and in_band(ev.m("E5", "final_pose_error_deg"), _about(5.0))
        ),
    ),
    _finding(
        "Fig. 8",
        "pose error grows with slack without TCA, and TCA reduces it: "
        "E5 > E3 > E4 and E6",
        ("E3", "E4", "E5", "E6"),
        lambda ev: " > ".join(
            f"{e} {100 * ev.m(e, 'final_pose_error_m'):.1f} cm"
            for e in sorted(
                ("E3", "E4", "E5", "E6"),
                key=lambda e: -ev.m(e, "final_pose_error_m"),
            )
        ),
        lambda ev: (
            ev.m("E5", "final_pose_error_m")
            > ev.m("E3", "final_pose_error_m")
            > max(ev.m(e, "final_pose_error_m") for e in ("E4", "E6"))
        ),
    ),
    _finding(
        "Fig. 7",
        "image-path drift grows with slack without TCA: E5 > E3 > E4",
        ("E3", "E4", "E5"),
        lambda ev: " > ".join(
            f"{e} {ev.m(e, 'image_path_max_deviation'):.3f}"
            for e in sorted(
                ("E3", "E4", "E5"), key=lambda e: -ev.m(e, "image_path_max_deviation")
            )
        ),
        lambda ev: (
            ev.m("E5", "image_path_max_deviation")
            > ev.m("E3", "image_path_max_deviation")
            > ev.m("E4", "image_path_max_deviation")
        ),
    ),
    _finding(
        "Fig. 7",
        "with TCA the image path is close to the straight line: E6 < E5, E4 < E3",
        ("E3", "E4", "E5", "E6"),
        lambda ev: (
            f"E4 {ev.m('E4', 'image_path_max_deviation'):.3f}, "
            f"E6 {ev.m('E6', 'image_path_max_deviation'):.3f}"
        ),
        lambda ev: (
            ev.m("E6", "image_path_max_deviation")
            < ev.m("E5", "image_path_max_deviation")
            and ev.m("E4", "image_path_max_deviation")
            < ev.m("E3", "image_path_max_deviation")
        ),
    ),
    _finding(
        "Sec. IV-B",
        "every experiment reaches s* (8 s trajectories)",
        EXPERIMENTS,
        lambda ev: ", ".join(
            f"{e} {fmt_value(ev.m(e, 'time_to_converge_s'), ' s', 1)}"
            for e in EXPERIMENTS
        ),
        lambda ev: all(ev.m(e, "converged") for e in EXPERIMENTS),
    ),
]


def evaluate(evidence: Evidence) -> list[dict]:
    """Every finding with the simulation's number and PASS / DIFFERS (n/a
    when an experiment it needs was not run)."""
    rows = []
    for f in FINDINGS:
        row = dict(section=f["section"], paper=f["paper"], why="")
        if not evidence.has(*f["needs"]):
            row.update(simulation="not run", verdict="n/a")
        else:
            try:
                row["simulation"] = f["measure"](evidence)
                row["verdict"] = "PASS" if f["verdict"](evidence) else "DIFFERS"
                why = f["why"]
                row["why"] = why(evidence) if callable(why) else why
            except (TypeError, KeyError, ZeroDivisionError) as e:
                row.update(simulation=f"cannot tell ({e})", verdict="DIFFERS")
        rows.append(row)
    return rows


# --- the report ---------------------------------------------------------------------


METRIC_ROWS = (
    ("slack recovery C1 / C2 [s]", None),
    ("final pose error [cm]", "final_pose_error_m"),
    ("final pose error [deg]", "final_pose_error_deg"),
    ("image-path max deviation [norm.]", "image_path_max_deviation"),
    ("final feature error ‖e‖", "final_feature_error"),
    ("min taut cables", "min_taut_cables"),
    ("max slack cables", "max_slack_cables"),
    ("Π > 0, fraction of time", "stable_fraction"),
    ("Π > 0 lost, total [s]", None),
    ("converged at [s]", "time_to_converge_s"),
)


def _metric_cell(ev: Evidence, name: str, label: str, field) -> str:
    m = ev.summary[name]
    if label.startswith("slack recovery"):
        r = m["slack_recovery_time_s"]
        return " / ".join(
            fmt_value(r[f"C{c}"]) if f"C{c}" in r else "–" for c in (1, 2)
        )
    if label.startswith("Π > 0 lost"):
        return fmt_value(ev.unstable_time(name))
    value = m[field]
    if field == "final_pose_error_m":
        return fmt_value(None if value is None else 100 * value, "", 1)
    if field == "stable_fraction":
        return fmt_value(value, "", 3)
    if field == "image_path_max_deviation":
        return fmt_value(value, "", 3)
    if field == "final_feature_error":
        return fmt_value(value, "", 4)
    return fmt_value(value)


def verdict_lines(rows: list[dict]) -> list[str]:
    """What `cdpr-drake reproduce` prints of the findings (findings.json's
    rows): the verdict counts, then each finding that DIFFERS with the
    simulation's number."""
    count = {v: sum(r["verdict"] == v for r in rows) for v in ("PASS", "DIFFERS")}
    not_run = len(rows) - count["PASS"] - count["DIFFERS"]
    lines = [
        f"{count['PASS']} of {len(rows)} findings reproduced (PASS), "
        f"{count['DIFFERS']} differ (DIFFERS)"
        + (f", {not_run} not run" if not_run else "")
    ]
    lines += [
        f"DIFFERS {r['section']}: {r['paper']}; simulation: {r['simulation']}"
        for r in rows
        if r["verdict"] == "DIFFERS"
    ]
    return lines


def report_text(evidence: Evidence, rows: list[dict], metas: dict, settings: str):
    names = [e for e in EXPERIMENTS if e in evidence.summary]
    n_pass = sum(r["verdict"] == "PASS" for r in rows)
    n_diff = sum(r["verdict"] == "DIFFERS" for r in rows)
    lines = [
        "# Reproducing Zake et al. (ICRA 2021), experiments E1–E6",
        "",
        f"Simulation settings: {settings}. Generated by `cdpr-drake reproduce`; "
        "every verdict below is computed from the run directories next to this "
        'file (analysis/reproduce.py, FINDINGS). "About x" counts as x/2 to 2x.',
        "",
        f"**{n_pass} findings reproduced, {n_diff} differ.**",
        "",
        "## The paper's findings beside the simulation",
        "",
        "| where | the paper | this simulation | verdict |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['section']} | {r['paper']} | {r['simulation']} | {r['verdict']} |"
        )
    differs = [r for r in rows if r["verdict"] == "DIFFERS"]
    if differs:
        lines += ["", "## Where the simulation differs, and why we think so", ""]
        for r in differs:
            why = r["why"] or "no explanation recorded"
            lines.append(f"- **{r['paper']}** ({r['simulation']}): {why}.")
    lines += [
        "",
        "## Metrics of each run (metrics.json)",
        "",
        "| metric | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for label, field in METRIC_ROWS:
        cells = [_metric_cell(evidence, n, label, field) for n in names]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    status = [
        f"{n}: {metas[n].get('status')}"
        + (f" ({metas[n]['failure']})" if metas[n].get("failure") else "")
        for n in metas
    ]
    lines += [
        "",
        "Run status: " + "; ".join(status) + ".",
        "",
        "Π is eq. 10 with the rows of cables below τ_t removed, recomputed "
        "offline from the logs (cdpr_drake/simulation/metrics.py); the online "
        "`stability_min_eig` agrees to round-off. Recovery is when a cable's "
        "measured tension reaches τ_t and stays there.",
        "",
        "## Figures",
        "",
        "![Fig. 6](figures/fig6_cables.png)",
        "![Fig. 7](figures/fig7_image_path.png)",
        "![Fig. 8](figures/fig8_pose_error.png)",
        "![Fig. 9](figures/fig9_stability.png)",
        "",
    ]
    return "\n".join(lines)


def analyse(out, metas: dict | None = None, settings: str = "") -> dict:
    """Metrics, figures, summary.json and report.md from the run directories
    in `out` (any of E1–E6 that exist). Returns the summary."""
    out = Path(out)
    runs, stability, summary = {}, {}, {}
    metas = dict(metas or {})
    for name in EXPERIMENTS:
        run_dir = out / name
        if not has_signals(run_dir):
            continue
        meta, s = read_run(run_dir)
        metas.setdefault(name, meta)
        runs[name] = (meta, s)
        stability[name] = stability_offline(meta, s)
        summary[name] = metrics_from_signals(meta, s, stability[name])
        write_json(run_dir / "metrics.json", summary[name])
    write_json(out / "summary.json", summary)
    if runs:
        figures.write_all(runs, out / "figures", stability=stability)
    evidence = Evidence(runs, summary, stability)
    rows = evaluate(evidence)
    write_json(out / "findings.json", rows)
    from analysis.tension_management import comparison_section

    text = report_text(evidence, rows, metas, settings) + comparison_section(out)
    (out / "report.md").write_text(text)
    return summary


def reproduce(
    out="runs/reproduce",
    camera="geometric",
    duration=None,
    overrides=(),
    experiments=EXPERIMENTS,
    jobs=None,
    tension_management=None,
    compare_tension_management=False,
    record=False,
) -> dict:
    """Runs E1–E6 and writes the report (module docstring). Returns the
    summary {name: metrics}. record keeps each run's Meshcat replay,
    out/E*/recording.html.

    tension_management ("tca", "tda", "none") replaces the TCA of the
    experiments that have one (E2, E4, E6); E1, E3, E5 stay VS alone. With
    compare_tension_management, E4 and E6 also run under every mode and the
    report gains the side-by-side table (analysis.tension_management)."""
    from analysis.tension_management import mode_overrides, run_comparison

    out = Path(out)
    start = time.perf_counter()
    common = scenario_overrides(camera, duration, overrides, record)
    extra = {}
    if tension_management is not None:
        extra = {n: mode_overrides(tension_management) for n in WITH_TCA}
    metas = run_all(out, experiments, common, jobs, extra)
    if compare_tension_management:
        run_comparison(out, common, jobs)
    settings = (
        f"{camera} camera"
        + (f", {duration:g} s runs" if duration is not None else "")
        + (f", overrides {list(overrides)}" if overrides else "")
        + (
            f", tension management {tension_management} in {', '.join(WITH_TCA)}"
            if tension_management is not None
            else ""
        )
        + f", {time.perf_counter() - start:.0f} s of wall time for the runs"
    )
    return analyse(out, metas, settings)
