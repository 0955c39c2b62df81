"""The README's table of the robot as built: the paper's experiments and
CoGiRo's E4 analogue with the paper's plant, then with pulleys, cable mass
and winch calibration in the truth (the controller keeps the paper's model).

    .venv/bin/python -m analysis.as_built [--out runs/as-built] [--jobs N]

prints the table in Markdown. The values are assumptions, stated here
because no published values were found for ACROBOT:
- 15 mm swivel pulleys entered upwards (+z), as on a laboratory frame;
- Dyneema SK78 2 mm braid, 2.5 g/m (975 kg/m³ × π·1 mm² is 3.06 g/m solid,
  about 80 % braid fill);
- drums known to ±0.2 % of their radius and the homing zero to 1 mm (σ).
CoGiRo: Dyneema 8 mm at 40 g/m on 8 cm pulleys, and a steel rope at
0.25 kg/m on the same pulleys.
"""

import argparse
from pathlib import Path

import numpy as np

from analysis.future_work import run_study_runs, true_goal_error
from analysis.metrics import stability_offline
from cdpr_drake.simulation.metrics import metrics_from_signals
from cdpr_drake.simulation.run_dir import read_run

ACROBOT_AS_BUILT = (
    "robot.pulley_radius_m=[0.015]",
    "robot.pulley_axis_W=[[0, 0, 1]]",
    "robot.cable_mass_per_length_kg_per_m=[0.0025]",
    "model_errors.drum_scale_error=!Uniform {min: -0.002, max: 0.002}",
    "model_errors.length_offset_error_m=!Gaussian {mean: 0, stddev: 0.001}",
)
COGIRO_PULLEYS = ("robot.pulley_radius_m=[0.08]", "robot.pulley_axis_W=[[0, 0, 1]]")

# name: (scenario, overrides), in the table's order.
PLAN = {
    "E1_paper": ("E1", ()),
    "E1_as_built": ("E1", ACROBOT_AS_BUILT),
    "E4_paper": ("E4", ()),
    "E4_as_built": ("E4", ACROBOT_AS_BUILT),
    "E6_paper": ("E6", ()),
    "E6_as_built": ("E6", ACROBOT_AS_BUILT),
    "cogiro_paper": ("cogiro_E4", ()),
    "cogiro_40g": (
        "cogiro_E4",
        COGIRO_PULLEYS + ("robot.cable_mass_per_length_kg_per_m=[0.04]",),
    ),
    "cogiro_250g": (
        "cogiro_E4",
        COGIRO_PULLEYS + ("robot.cable_mass_per_length_kg_per_m=[0.25]",),
    ),
}
ROWS = (
    ("E1 paper model / as built", ("E1_paper", "E1_as_built")),
    ("E4 paper model / as built", ("E4_paper", "E4_as_built")),
    ("E6 paper model / as built", ("E6_paper", "E6_as_built")),
    (
        "cogiro_E4 paper / 40 g/m / 250 g/m",
        ("cogiro_paper", "cogiro_40g", "cogiro_250g"),
    ),
)


def run_summary(run_dir) -> dict:
    """Where the platform ends (m from its goal), how far the pose estimate
    is from it (m), the peak true tension (N), the sag at the end (m: the
    largest of the cables') and each slack cable's recovery (s)."""
    meta, s = read_run(run_dir)
    metrics = metrics_from_signals(meta, s, stability_offline(meta, s))
    end = -1
    estimate = np.linalg.norm(np.asarray(s["p_WP_hat"])[end] - s["p_WP"][end])
    return {
        "status": meta.get("status"),
        "goal_error_m": true_goal_error(meta, s),
        "estimate_error_m": float(estimate),
        "peak_tension_N": float(np.max(s["tension_true"])),
        "winch_excess_N": (
            float(np.max(np.asarray(s["tension_winch"]) - s["tension_true"]))
            if "tension_winch" in s
            else 0.0
        ),
        "recovery_s": metrics.get("slack_recovery_time_s") or {},
    }


def _recovery(r: dict) -> str:
    return ", ".join(f"{c} {t:.2f} s" for c, t in sorted(r.items()) if t is not None)


def table(summaries: dict) -> str:
    """The Markdown table of `summaries` (run name: run_summary)."""
    lines = [
        "| run | goal error | pose estimate off by | peak tension | slack recovery |",
        "|---|---|---|---|---|",
    ]
    for label, names in ROWS:
        runs = [summaries[n] for n in names]
        lines.append(
            f"| {label} | "
            + " / ".join(f"{r['goal_error_m'] * 1e3:.2f}" for r in runs)
            + " mm | "
            + " / ".join(f"{r['estimate_error_m'] * 1e3:.1f}" for r in runs)
            + " mm | "
            + " / ".join(f"{r['peak_tension_N']:.1f}" for r in runs)
            + " N | "
            + " / ".join(_recovery(r["recovery_s"]) or "none" for r in runs)
            + " |"
        )
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/as-built"))
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    run_study_runs(args.out, {"runs": PLAN}, jobs=args.jobs)
    summaries = {n: run_summary(args.out / "runs" / n) for n in PLAN}
    print(table(summaries))
    for name, r in summaries.items():
        if r["status"] != "ok":
            print(f"{name}: {r['status']}")


if __name__ == "__main__":
    main()
