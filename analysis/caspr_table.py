"""What the plant demo, the workspace and an E4-like closed loop do on every
spatial single-link robot of CASPR's model library: the README's table.

CASPR's models are not part of this repository. Clone CASPR
(github.com/darwinlau/CASPR, BSD-3-Clause) and give this script its folder
of spatial robots:

    python -m analysis.caspr_table \\
        CASPR/data/model_config/models/SCDM/spatial_manipulators \\
        --out runs/caspr_table

Every model folder and every cable set in it is one row. The robot is read by
`caspr:FOLDER#SET` (cdpr_drake/model/caspr.py); the camera, the tag, the goal
and the loop's numbers come from the one rule of
cdpr_drake/model/robot_setup.py, with τ_t at least CASPR's force_min. Each
row: the plant demo (its default profile from the robot's initial pose), the
static feasible workspace at the initial orientation with every tension in
[τ_t, τ_max] (its volume and the share of the frame's box), and the E4-like
run (converged or not, the final pose error, Π > 0), or why each was refused.
Writes table.md and table.json in --out, and the runs under it.
"""

import argparse
import math
from pathlib import Path

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import write_json
from cdpr_drake.model.caspr import read_caspr
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.robot_setup import (
    SetupRule,
    e4_like_scenario,
    initial_pose,
    tau_threshold,
)
from cdpr_drake.model.workspace import default_bounds, trace_workspace


def model_folders(root) -> list[Path]:
    """The folders under `root` holding a <name>_bodies.xml."""
    return sorted(p.parent for p in Path(root).glob("*/*_bodies.xml"))


def _refused(e: Exception) -> str:
    return "refused: " + " ".join(str(e).split())


def plant_demo_cell(spec: str, out: Path) -> dict:
    """The plant demo's default run on the robot."""
    from cdpr_drake.assembly.plant_demo import PlantDemoConfig
    from cdpr_drake.simulation.plant_demo import run

    try:
        meta = run(PlantDemoConfig(robot=spec, record=False), out).meta
    except ConfigError as e:
        return {"status": _refused(e)}
    start = meta.get("start", {})
    return {
        "status": meta["status"]
        + (f" ({meta['failure']})" if meta.get("failure") else ""),
        "start": start.get("method"),
        "start_offset_m": start.get("distance_from_requested_m"),
    }


def workspace_cell(spec: str, tau_t: float, resolution: int) -> dict:
    """The static feasible workspace at the initial orientation, τ ≥ τ_t."""
    try:
        robot = load_robot(spec)
        X0 = initial_pose(robot)
        ws = trace_workspace(robot, [X0.rotation()], tau_t, None, resolution)
    except ConfigError as e:
        return {"status": _refused(e)}
    box = default_bounds(robot)
    return {
        "status": "ok",
        "volume_m3": ws.volume,
        "share_of_box": ws.num_feasible / ws.feasible.size,
        "box_m3": float(np.prod(box[1] - box[0])),
    }


def closed_loop_cell(spec: str, force_min: float, out: Path) -> dict:
    """The E4-like run by the rule, or why it was refused."""
    from cdpr_drake.simulation.closed_loop import run
    from cdpr_drake.simulation.metrics import compute_metrics, poses
    from cdpr_drake.simulation.run_dir import read_run

    try:
        scenario = e4_like_scenario(spec, force_min_N=force_min)
        run_dir = run(scenario, out)
    except ConfigError as e:
        return {"status": _refused(e)}
    meta = run_dir.meta
    cell = {
        "status": meta["status"]
        + (f" ({meta['failure']})" if meta.get("failure") else ""),
        "tau_t_N": scenario.tca.tau_threshold_N,
        "move_m": float(
            np.linalg.norm(
                np.subtract(scenario.desired_pose.xyz, scenario.initial_pose.xyz)
            )
        ),
    }
    if (run_dir.path / "signals.npz").exists():
        m = compute_metrics(run_dir.path)
        _, signals = read_run(run_dir.path)
        X_end = poses(signals["p_WP"][-1:], signals["quat_WP"][-1:])[0]
        X_goal = scenario.desired_pose.to_rigid_transform()
        angle = (X_goal.rotation().inverse() @ X_end.rotation()).ToAngleAxis().angle()
        cell.update(
            converged=m["converged"],
            time_to_converge_s=m["time_to_converge_s"],
            goal_error_m=float(
                np.linalg.norm(X_end.translation() - X_goal.translation())
            ),
            goal_error_deg=float(np.degrees(angle)),
            estimate_error_m=m["final_pose_error_m"],
            stable_fraction=m["stable_fraction"],
            min_taut_cables=m["min_taut_cables"],
            peak_tension_N=m["peak_tension_N"],
        )
    return cell


def rows(root, out: Path, resolution: int = 10) -> list[dict]:
    """One row per model folder and cable set under `root`."""
    table = []
    for folder in model_folders(root):
        try:
            sets = read_caspr(folder).cable_sets
        except ConfigError as e:
            table.append({"model": folder.name, "cable_set": "", "read": _refused(e)})
            continue
        for cable_set in sets:
            model = read_caspr(folder, cable_set)
            spec = f"caspr:{folder}#{cable_set}"
            name = f"{model.name}-{cable_set}"
            row = {
                "model": model.name,
                "cable_set": cable_set,
                "default": cable_set == model.default_cable_set,
                "cables": model.num_cables,
                "mass_kg": model.mass_kg,
                "notes": model.warnings(),
            }
            force_min = min(c.force_min_N for c in model.cables)
            try:
                tau_t = tau_threshold(load_robot(spec), SetupRule(), force_min)
            except ConfigError as e:
                row["read"] = _refused(e)
                table.append(row)
                continue
            row["read"] = "ok"
            row["plant_demo"] = plant_demo_cell(spec, out / name / "plant-demo")
            row["workspace"] = workspace_cell(spec, tau_t, resolution)
            row["closed_loop"] = closed_loop_cell(spec, force_min, out / name / "E4")
            table.append(row)
            print(markdown_row(row), flush=True)
    return table


def _plant_text(c: dict) -> str:
    if c["status"] != "ok":
        return c["status"]
    if c.get("start") == "maxmin":
        return "ok"
    return f"ok, started {c['start']} {1e3 * c['start_offset_m']:.0f} mm off"


def _workspace_text(c: dict) -> str:
    if c["status"] != "ok":
        return c["status"]
    return f"{c['volume_m3']:.3g} m³ ({100 * c['share_of_box']:.0f} % of the box)"


def _loop_text(c: dict) -> str:
    if not c["status"].startswith(("ok", "failed")):
        return c["status"]
    text = c["status"]
    if "converged" in c:
        if c["converged"]:
            text = f"converges in {c['time_to_converge_s']:.1f} s"
        else:
            text += ", not converged"
        error = c["goal_error_m"]
        if math.isfinite(error):
            text += (
                f", ends {1e3 * error:.1f} mm / {c['goal_error_deg']:.2f}° "
                "from the goal"
            )
        text += f", Π > 0 {100 * c['stable_fraction']:.0f} % of the time"
    return text + f" (τ_t {c['tau_t_N']:g} N, move {c['move_m']:.2f} m)"


def markdown_row(row: dict) -> str:
    name = row["model"] + ("" if row.get("default", True) else f" ({row['cable_set']})")
    if row["read"] != "ok":
        return f"| {name} | | | {row['read']} | | |"
    return (
        f"| {name} | {row['cables']} | {row['mass_kg']:g} | "
        f"{_plant_text(row['plant_demo'])} | {_workspace_text(row['workspace'])} | "
        f"{_loop_text(row['closed_loop'])} |"
    )


def markdown(table: list[dict]) -> str:
    head = (
        "| CASPR model (cable set) | cables | mass, kg | plant demo | "
        "SFW at the initial orientation, τ ∈ [τ_t, τ_max] | E4-like closed loop |\n"
        "|---|---|---|---|---|---|\n"
    )
    return head + "".join(markdown_row(r) + "\n" for r in table)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", help="CASPR's spatial_manipulators folder")
    parser.add_argument("--out", default="runs/caspr_table")
    parser.add_argument("--resolution", type=int, default=10, help="cells per axis")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = rows(args.models, out, args.resolution)
    write_json(out / "table.json", table)
    (out / "table.md").write_text(markdown(table))
    print(f"caspr_table: {len(table)} rows -> {out / 'table.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
