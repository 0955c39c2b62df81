"""The paper's Sec. IV-D as a script: the tracking scenario with and without
TCA, side by side (two processes), then the per-lap figure of both and a
summary of their metrics.

    python diagrams/tracking.py --laps 50 --out runs/tracking
"""

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# Run from a checkout without installing: the repository root holds analysis/.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analysis.tracking_report import plot_laps  # noqa: E402
from cdpr_drake.model.tracking import load_tracking_scenario
from cdpr_drake.simulation.tracking import run_tracking


def _run(out: str, laps: int, tca: bool, overrides: list[str]) -> dict:
    scenario = load_tracking_scenario(
        "tracking", [*overrides, f"laps={laps}", f"tca.enabled={str(tca).lower()}"]
    )
    return run_tracking(scenario, out)


KEYS = (
    "status",
    "failure_reason",
    "laps_completed",
    "failure_lap",
    "sim_time_s",
    "wall_time_per_lap_s",
    "cpu_time_per_lap_s",
    "extrapolated_wall_time_700_laps_min",
    "pose_error_mean_m",
)

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="runs/tracking")
    parser.add_argument("--laps", type=int, default=50)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    out = Path(args.out)
    runs = {"vs": out / "vs", "vs_tca": out / "vs_tca"}
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = {
            name: pool.submit(_run, str(path), args.laps, name == "vs_tca", args.set)
            for name, path in runs.items()
        }
        summary = {
            name: {k: f.result().get(k) for k in KEYS} for name, f in futures.items()
        }
    figure = plot_laps(list(runs.values()), out / "laps.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    print(f"figure: {figure}")
