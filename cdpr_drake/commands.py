"""The subcommands of `cdpr-drake`, each a thin layer over the library."""

import json
import math
import os
import sys
from pathlib import Path

from cdpr_drake.common.errors import ConfigError

# The commands write their figures to files, with no window whatever the
# display; the library picks no backend, so a notebook keeps its own. Through
# the environment where matplotlib is not imported yet, so that a command
# that draws nothing does not pay for importing it.
if "matplotlib" in sys.modules:
    sys.modules["matplotlib"].use("Agg")
else:
    os.environ["MPLBACKEND"] = "Agg"


# --resolution's bound: 100³ = 1e6 LPs is about an hour on this machine.
MAX_WORKSPACE_RESOLUTION = 100


def add_all(sub) -> None:
    p = sub.add_parser(
        "plant-demo",
        help="drive the robot with a scripted winch profile (no controller)",
    )
    p.add_argument("--out", default="runs/plant-demo", help="run directory")
    p.add_argument("--robot", default="acrobot", help="built-in name or YAML file")
    p.add_argument("--duration", type=float, default=None, help="seconds")
    p.add_argument("--log-rate", type=float, default=100.0, help="Hz")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a setting, YAML syntax, e.g. initial_pose.xyz=[0, 0, 0.5]",
    )
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.add_argument("--no-record", action="store_true", help="no recording.html replay")
    p.add_argument("--meshcat", action="store_true", help="live view in Meshcat")
    p.set_defaults(func=plant_demo)

    p = sub.add_parser("run", help="run one closed-loop experiment (E1-E6, ...)")
    p.add_argument(
        "experiment",
        nargs="?",
        default=None,
        help="built-in scenario (E1..E6) or a YAML file",
    )
    p.add_argument("--scenario-file", default=None, help="a scenario YAML file")
    p.add_argument("--out", default=None, help="run directory (runs/EXPERIMENT)")
    p.add_argument("--camera", choices=["geometric", "rendered"], default=None)
    p.add_argument(
        "--ideal", action="store_true", help="truth = nominal model, noiseless sensors"
    )
    p.add_argument("--duration", type=float, default=None, help="seconds")
    p.add_argument("--log-rate", type=float, default=None, help="Hz")
    p.add_argument("--seed", type=int, default=None, help="the scenario's seed")
    p.add_argument("--tca", dest="tca", action="store_true", default=None)
    p.add_argument("--no-tca", dest="tca", action="store_false")
    _add_tension_management(p)
    p.add_argument(
        "--law",
        choices=["2.5d", "ibvs", "pbvs"],
        default=None,
        help="the servo law: the paper's 2.5D, IBVS on the corners, or PBVS",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, YAML syntax (repeatable)",
    )
    p.add_argument("--no-record", action="store_true", help="no recording.html replay")
    p.add_argument("--meshcat", action="store_true", help="live view in Meshcat")
    p.set_defaults(func=run_experiment)

    p = sub.add_parser("diagram", help="write the Graphviz picture of Fig. 4")
    p.add_argument("--out", default="fig4.svg", help=".svg, .png, .pdf or .dot")
    p.add_argument("experiment", nargs="?", default="E4")
    p.add_argument(
        "--with-loggers",
        action="store_true",
        help="also draw the log sinks and the exported output ports",
    )
    p.set_defaults(func=write_diagram)

    p = sub.add_parser(
        "workspace", help="trace the static or wrench-feasible workspace"
    )
    p.add_argument("--robot", default="acrobot", help="built-in name or YAML file")
    p.add_argument("--tau-min", type=float, default=1.0, help="τ_lb, N")
    p.add_argument("--tau-max", type=float, default=None, help="N (robot's max)")
    p.add_argument(
        "--orientation",
        action="append",
        default=[],
        metavar="RX,RY,RZ",
        help="deg, ViSP Rxyz; repeat for a set (write --orientation=-18,10,4)",
    )
    p.add_argument("--resolution", type=int, default=20, help="cells per axis")
    p.add_argument("--force", default=None, metavar="FX,FY,FZ", help="WFW box, N")
    p.add_argument("--torque", default=None, metavar="TX,TY,TZ", help="WFW box, N m")
    p.add_argument(
        "--scenario",
        default=None,
        help="report τ_t on this scenario's straight path (default: E4 for acrobot)",
    )
    p.add_argument("--out", default="runs/workspace", help="figure directory")
    p.set_defaults(func=workspace)

    p = sub.add_parser(
        "import-caspr", help="convert a CASPR robot model (XML) to a robot YAML file"
    )
    p.add_argument("path", help="CASPR model folder, or its <name>_bodies.xml")
    p.add_argument("--cable-set", default=None, metavar="ID", help="(the default)")
    p.add_argument("--out", required=True, help="robot YAML file to write")
    p.set_defaults(func=import_caspr)

    p = sub.add_parser(
        "reproduce",
        help="run E1-E6 and compare with the paper (figures, report.md)",
    )
    p.add_argument("--out", default="runs/reproduce", help="output folder")
    p.add_argument("--camera", choices=["geometric", "rendered"], default="geometric")
    p.add_argument("--duration", type=float, default=None, help="seconds per run")
    p.add_argument(
        "--experiments", nargs="+", default=None, metavar="E", help="E1..E6 (all)"
    )
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (cores)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field in every run, YAML syntax (repeatable)",
    )
    _add_tension_management(p)
    p.add_argument(
        "--compare-tension-management",
        action="store_true",
        help="also run E4 and E6 under tca, tda and none; a side-by-side table",
    )
    p.add_argument(
        "--record", action="store_true", help="keep each run's recording.html replay"
    )
    p.set_defaults(func=reproduce)

    p = sub.add_parser(
        "study", help="a study of runs with findings and a report (future-work)"
    )
    p.add_argument("name", choices=["future-work"], help="the study")
    p.add_argument("--out", default="runs/future-work", help="output folder")
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (cores)")
    p.add_argument("--quick", action="store_true", help="three 2 s runs (tests)")
    p.set_defaults(func=study)

    p = sub.add_parser(
        "tracking", help="follow a mobile robot's tag round a track for laps"
    )
    p.add_argument("--laps", type=int, default=None, help="laps (scenario: 700)")
    p.add_argument("--duration", type=float, default=None, help="seconds, at most")
    p.add_argument("--tca", dest="tca", action="store_true", default=None)
    p.add_argument("--no-tca", dest="tca", action="store_false")
    p.add_argument("--out", default=None, help="run directory (runs/tracking)")
    p.add_argument("--scenario-file", default=None, help="a tracking YAML file")
    p.add_argument("--seed", type=int, default=None, help="the scenario's seed")
    p.add_argument("--no-plot", action="store_true", help="skip the per-lap figure")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, YAML syntax (repeatable)",
    )
    p.set_defaults(func=tracking)

    p = sub.add_parser(
        "sweep", help="a parameter grid or Monte-Carlo study in worker processes"
    )
    p.add_argument(
        "spec", help="a sweep spec YAML file, or a packaged spec's name (e4_kc_slack)"
    )
    p.add_argument("--out", default=None, help="folder (runs/sweeps/NAME)")
    p.add_argument("--workers", type=int, default=None, help="local workers (cores)")
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="use this Dask cluster"
    )
    p.add_argument(
        "--max-runs", type=int, default=None, help="refuse a larger spec (1000)"
    )
    p.add_argument(
        "--sample-wall-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="kill a sample after this (120 s + 10 s per simulated second)",
    )
    p.set_defaults(func=sweep)

    p = sub.add_parser(
        "show", help="a run directory's status, simulated time, samples and files"
    )
    p.add_argument("run_dir", help="the run directory")
    p.add_argument("--json", action="store_true", help="print it as JSON")
    p.set_defaults(func=show)

    p = sub.add_parser(
        "export",
        help="write a run as ROS 2 messages (MCAP) for Foxglove, PlotJuggler, ros2 bag",
    )
    p.add_argument("run_dir", help="the run directory (finished or killed)")
    p.add_argument(
        "--mcap",
        action="store_true",
        help="an MCAP file of ROS 2 messages (the one format, so the default)",
    )
    p.add_argument("--out", default=None, help="the file (RUN_DIR/run.mcap)")
    p.set_defaults(func=export)

    p = sub.add_parser(
        "check", help="validate a scenario, robot, fault list or sweep spec, no run"
    )
    p.add_argument("file", help="a YAML file (a CASPR model: its folder or XML)")
    p.add_argument(
        "--kind",
        choices=["scenario", "tracking", "robot", "faults", "sweep", "caspr"],
        default=None,
        help="what the file is (read from its content if not given)",
    )
    p.set_defaults(func=check)

    p = sub.add_parser(
        "check-physics",
        help="check a run's physics: balance at rest, no pushing, no energy made",
    )
    p.add_argument("run_dir", help="the run directory")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=check_physics)

    p = sub.add_parser("bench", help="measure the speed figures against their targets")
    p.add_argument("--json", default=None, help="also write the figures here")
    p.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    p.add_argument(
        "--quick", action="store_true", help="skip the rendered reproduce (~20 s)"
    )
    p.add_argument(
        "--against",
        default=None,
        metavar="FOLDER",
        help="also time E4's loop and a tracking lap in this other checkout "
        "(its .venv made by `make venv`), alternately with this one",
    )
    p.set_defaults(func=bench)


def _positive(value, field):
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"{field}: expected a positive finite number, got {value}")


def _report(name: str, meta: dict, summary: str, path) -> int:
    """Prints a run's outcome in one line and returns its exit status
    (harness.exit_status: 0 ok, 1 failed, 130/143 for SIGINT/SIGTERM)."""
    from cdpr_drake.simulation.harness import exit_status

    print(
        f"{name}: {meta['status']}"
        + (f" ({meta['failure']})" if meta.get("failure") else "")
        + f", {summary} -> {path}"
    )
    return exit_status(meta)


def _simulated(meta: dict) -> str:
    rtf = meta.get("real_time_factor")
    return f"{meta['sim_time_s']:.2f} s simulated" + (
        f" at {rtf:.1f}x real time" if rtf else ""
    )


def plant_demo(args) -> int:
    from cdpr_drake.assembly.plant_demo import PlantDemoConfig, load_plant_demo_config
    from cdpr_drake.model.scenario import load_robot_checked
    from cdpr_drake.simulation.plant_demo import run

    _positive(args.duration, "--duration")
    _positive(args.log_rate, "--log-rate")
    robot = load_robot_checked(args.robot)  # bad input is refused before the run
    config = PlantDemoConfig(
        robot=args.robot,
        log_rate_hz=args.log_rate,
        seed=args.seed,
        record=not args.no_record,
    )
    if args.duration is not None:
        config.duration_s = args.duration
    config = load_plant_demo_config(config, robot, args.set)
    meshcat = None
    if args.meshcat:
        from cdpr_drake.systems.visualizer import make_meshcat

        meshcat = make_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
    run_dir = run(config, Path(args.out), meshcat=meshcat)
    meta = run_dir.meta
    start = meta.get("start", {})
    if start.get("method") == "geometrico-static":
        print(
            f"plant-demo: the cables cannot hold the platform at the requested "
            f"pose; it starts where they can, "
            f"{1e3 * start['distance_from_requested_m']:.1f} mm and "
            f"{start['angle_from_requested_deg']:.1f} deg from it"
        )
    if meshcat is not None and sys.stdin.isatty():
        # The replay is in the live viewer now; keep serving it.
        input(f"Meshcat stays at {meshcat.web_url()}; press Enter to quit. ")
    if not args.no_plot and (run_dir.path / "signals.npz").exists():
        from analysis.plots import plot_plant_demo

        plot_plant_demo(run_dir.path)
    return _report("plant-demo", meta, _simulated(meta), run_dir.path)


def sweep(args) -> int:
    from analysis.sweep import DEFAULT_MAX_RUNS, load_spec, sweep

    spec = load_spec(args.spec)
    out = Path(args.out or f"runs/sweeps/{spec.name}")
    try:
        table = sweep(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            max_runs=DEFAULT_MAX_RUNS if args.max_runs is None else args.max_runs,
            sample_wall_limit_s=args.sample_wall_limit,
        )
    except KeyboardInterrupt as e:
        from cdpr_drake.simulation.harness import EXIT_STATUS, interrupt_signal

        name = interrupt_signal(e)
        print(
            f"sweep {spec.name}: interrupted ({name}); each sample's status -> "
            f"{out / 'summary.csv'}; run it again to resume",
            file=sys.stderr,
        )
        return EXIT_STATUS[name]
    n_ok = sum(r["status"] == "ok" for r in table)
    print(f"sweep {spec.name}: {n_ok} of {len(table)} ok -> {out / 'summary.csv'}")
    return 0


def export(args) -> int:
    from cdpr_drake.simulation.export import export_mcap

    done = export_mcap(Path(args.run_dir), args.out)
    print(
        f"export: {sum(done.counts.values())} messages on {len(done.counts)} "
        f"topics -> {done.path}"
    )
    return 0


def check(args) -> int:
    from analysis.check import KIND_NAMES, check_file

    kind, summary = check_file(Path(args.file), args.kind)
    print(f"check: {args.file}: a valid {KIND_NAMES[kind]} ({summary})")
    return 0


def show(args) -> int:
    """Prints what run_dir.describe_run tells of a run directory; a
    "running" run whose process is gone is reported killed."""
    from cdpr_drake.simulation.run_dir import describe_run

    d = describe_run(Path(args.run_dir))
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(
        f"{d['path']}: {d['status']}"
        + (f" ({d['failure']})" if d["failure"] else "")
        + f", {d['experiment']}: {d['sim_time_s']:.2f} s simulated, "
        f"{d['samples']} samples"
    )
    print(f"  files: {', '.join(d['files'])}")
    return 0


def bench(args) -> int:
    from analysis.bench import run_benchmarks

    if args.repeat < 1:
        raise ConfigError(f"--repeat: expected at least 1, got {args.repeat}")
    results = run_benchmarks(
        repeat=args.repeat, quick=args.quick, against_folder=args.against
    )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


def scenario_from_args(args):
    """The scenario a `run` command line asks for, overrides applied."""
    from cdpr_drake.model.scenario import load_scenario

    source = args.scenario_file or args.experiment or "E4"
    if args.scenario_file and args.experiment:
        raise ConfigError("experiment: give a name or --scenario-file, not both")
    overrides = list(args.set)
    _positive(args.duration, "--duration")
    _positive(args.log_rate, "--log-rate")
    if args.camera:
        overrides.append(f"camera.mode={args.camera}")
    if args.ideal:
        overrides.append("ideal=true")
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    if args.log_rate is not None:
        overrides.append(f"log_rate_hz={args.log_rate}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    if args.tca is not None:
        overrides.append(f"tca.enabled={'true' if args.tca else 'false'}")
    from cdpr_drake.model.scenario import tension_management_overrides

    overrides += tension_management_overrides(args.tension_management)
    if getattr(args, "law", None) is not None:
        overrides.append(f"servo.law={args.law}")
    if args.no_record:
        overrides.append("record=false")
    return load_scenario(source, overrides)


def _add_tension_management(p) -> None:
    p.add_argument(
        "--tension-management",
        choices=["tca", "tda", "none"],
        default=None,
        help="eq. 11's TCA, the TDA-based length correction, or VS alone",
    )


def run_experiment(args) -> int:
    from cdpr_drake.simulation.closed_loop import run

    scenario = scenario_from_args(args)
    out = Path(args.out or f"runs/{scenario.experiment}")
    meshcat = None
    if args.meshcat or scenario.record:
        from cdpr_drake.systems.visualizer import make_meshcat

        meshcat = make_meshcat()
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}")
    run_dir = run(scenario, out, meshcat=meshcat)
    meta = run_dir.meta
    metrics = _write_metrics(run_dir.path) if meta.get("samples", 0) >= 2 else None
    status = _report(scenario.experiment, meta, _simulated(meta), run_dir.path)
    if metrics is not None and meta["status"] == "ok":
        for line in run_summary(metrics, run_dir.path):
            print(f"  {line}")
    return status


def _write_metrics(path) -> dict | None:
    """Writes a run directory's metrics.json when it holds signals; returns
    the metrics, or None (no signals, or signals the metrics cannot be read
    from: one line on stderr says why). `run` asks for two samples at
    least: a fraction of the time needs one interval."""
    from cdpr_drake.simulation.metrics import METRICS_FILE, write_metrics
    from cdpr_drake.simulation.run_dir import has_signals

    if not has_signals(path):
        return None
    try:
        return json.loads(write_metrics(path).read_text())
    except (ValueError, IndexError, KeyError) as e:
        print(f"{METRICS_FILE}: not written ({e})", file=sys.stderr)
        return None


def run_summary(metrics: dict, path) -> list[str]:
    """What `run` prints under its outcome line, from its metrics.json: when
    the features converged, the final pose-estimation error, when each
    cable slack at the start was taut again, the time with Π > 0 (eq. 10),
    and the files of the run directory."""
    t_conv = metrics["time_to_converge_s"]
    lines = [
        f"converged at {t_conv:.2f} s" if t_conv is not None else "not converged",
        f"final pose-estimation error {100 * metrics['final_pose_error_m']:.2f} cm, "
        f"{metrics['final_pose_error_deg']:.2f} deg",
    ]
    recovery = metrics["slack_recovery_time_s"]
    if recovery:
        lines.append(
            "slack recovery: "
            + ", ".join(
                f"{c} at {t:.2f} s" if t is not None else f"{c} never"
                for c, t in recovery.items()
            )
        )
    else:
        lines.append("no cable slack at the start")
    lost = sum(b - a for a, b in metrics["unstable_intervals"])
    lines.append(
        f"Π > 0 for {100 * metrics['stable_fraction']:.1f} % of the run"
        + (f" (lost for {lost:.2f} s)" if lost > 0 else "")
    )
    files = sorted(p.name for p in Path(path).iterdir() if not p.name.startswith("."))
    lines.append(f"files: {', '.join(files)}")
    return lines


def write_diagram(args) -> int:
    from analysis.block_diagram import write_diagram
    from cdpr_drake.assembly.closed_loop import make_diagram
    from cdpr_drake.model.scenario import load_scenario

    if Path(args.out).suffix not in (".svg", ".png", ".pdf", ".dot"):
        raise ConfigError(
            f"--out: expected a .svg, .png, .pdf or .dot file, got {args.out}"
        )
    diagram, _ = make_diagram(load_scenario(args.experiment))
    out = write_diagram(diagram, args.out, with_loggers=args.with_loggers)
    print(f"diagram: {out}")
    return 0


def _triple(text, field):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ConfigError(f"{field}: expected three numbers a,b,c, got {text!r}")
    return values


def workspace(args) -> int:
    import numpy as np

    from analysis.workspace_plots import plot_workspace
    from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
    from cdpr_drake.model.robot import load_robot
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.model.workspace import (
        largest_feasible_tau_lb,
        straight_path,
        trace_workspace,
        wrench_box,
    )

    robot = load_robot(args.robot)
    rotations = [
        pose_from_xyz_rxyz_deg([0, 0, 0], _triple(o, "--orientation")).rotation()
        for o in args.orientation
    ] or None
    force = _triple(args.force, "--force") if args.force else [0.0] * 3
    torque = _triple(args.torque, "--torque") if args.torque else [0.0] * 3
    wrenches = wrench_box(force, torque)
    if not 2 <= args.resolution <= MAX_WORKSPACE_RESOLUTION:
        # The grid has resolution³ cells, one LP each.
        raise ConfigError(
            f"--resolution: expected 2 to {MAX_WORKSPACE_RESOLUTION} cells per "
            f"axis, got {args.resolution}"
        )
    ws = trace_workspace(
        robot, rotations, args.tau_min, args.tau_max, args.resolution, None, wrenches
    )
    print(
        f"{ws.kind} of {robot.name}: τ ∈ [{ws.tau_lb:g}, {ws.tau_max:g}] N, "
        f"{len(ws.orientations)} orientation(s), {ws.num_feasible} of "
        f"{ws.feasible.size} cells: volume {ws.volume:.4f} m³"
    )
    name = args.scenario or ("E4" if robot.name == "acrobot" else None)
    path = None
    if name:
        scenario = load_scenario(name)
        poses = straight_path(
            scenario.initial_pose.to_rigid_transform("initial_pose"),
            scenario.desired_pose.to_rigid_transform("desired_pose"),
            41,
        )
        path = np.array([X.translation() for X in poses])
        tau_t = largest_feasible_tau_lb(robot, poses, wrenches, args.tau_max)
        print(
            f"τ_t: the path of {name} stays in the {ws.kind} for τ_lb ≤ "
            f"{tau_t:.3f} N (scenario uses {scenario.tca.tau_threshold_N:g} N)"
        )
    for f in plot_workspace(ws, Path(args.out), robot.p_WA, path):
        print(f"figure: {f}")
    return 0


def check_physics(args) -> int:
    """Exit 0 when every check passes, 1 when one fails."""
    from cdpr_drake.simulation.check_physics import check_physics as check

    report = check(args.run_dir)
    if args.json:
        print(json.dumps(report.to_dict(), indent=1))
    else:
        print(f"check-physics: {report.run_dir}")
        for line in report.lines():
            print(f"  {line}")
    return 0 if report.passed else 1


def import_caspr(args) -> int:
    from pydrake.common.yaml import yaml_dump_typed

    from cdpr_drake.common.files import atomic_write
    from cdpr_drake.model.caspr import CASPR_PREFIX, read_caspr, yaml_header
    from cdpr_drake.model.robot import load_robot_config
    from cdpr_drake.model.scenario import load_robot_checked

    if "#" in args.path:
        raise ConfigError(f"path: expected no '#' (use --cable-set), got {args.path}")
    spec = CASPR_PREFIX + args.path + (f"#{args.cable_set}" if args.cable_set else "")
    robot = load_robot_checked(spec)  # a file is written only for a valid robot
    text = yaml_header(read_caspr(args.path, args.cable_set)) + yaml_dump_typed(
        load_robot_config(spec)
    )
    out = Path(args.out)
    atomic_write(out, lambda f: f.write(text.encode()))
    print(
        f"import-caspr: {robot.name}, {robot.num_cables} cables, "
        f"{robot.mass:g} kg -> {out}"
    )
    return 0


def reproduce(args) -> int:
    from analysis.reproduce import EXPERIMENTS, reproduce

    _positive(args.duration, "--duration")
    _positive(args.jobs, "--jobs")
    experiments = tuple(args.experiments or EXPERIMENTS)
    unknown = [e for e in experiments if e not in EXPERIMENTS]
    if unknown:
        raise ConfigError(
            f"--experiments: expected some of {list(EXPERIMENTS)}, got {unknown}"
        )
    out = Path(args.out)
    summary = reproduce(
        out,
        camera=args.camera,
        duration=args.duration,
        overrides=args.set,
        experiments=experiments,
        jobs=args.jobs,
        tension_management=args.tension_management,
        compare_tension_management=args.compare_tension_management,
        record=args.record,
    )
    print(f"reproduce: {len(summary)} runs -> {out / 'report.md'}")
    findings = out / "findings.json"
    if findings.exists():
        from analysis.reproduce import verdict_lines

        for line in verdict_lines(json.loads(findings.read_text())):
            print(f"  {line}")
    return 0 if len(summary) == len(experiments) else 1


def study(args) -> int:
    from analysis.future_work import future_work

    _positive(args.jobs, "--jobs")
    out = Path(args.out)
    rows = future_work(out, quick=args.quick, jobs=args.jobs)
    answered = sum(r["verdict"] != "n/a" for r in rows)
    print(f"study {args.name}: {answered} findings -> {out / 'report.md'}")
    return 0


def tracking(args) -> int:
    from cdpr_drake.model.tracking import load_tracking_scenario
    from cdpr_drake.simulation.tracking import run_tracking

    _positive(args.duration, "--duration")
    if args.laps is not None and args.laps < 1:
        raise ConfigError(f"--laps: expected a whole number ≥ 1, got {args.laps}")
    overrides = list(args.set)
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
        if args.laps is None:
            overrides.append("laps=null")  # the duration alone ends the run
    if args.laps is not None:
        overrides.append(f"laps={args.laps}")
    if args.tca is not None:
        overrides.append(f"tca.enabled={'true' if args.tca else 'false'}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    scenario = load_tracking_scenario(args.scenario_file or "tracking", overrides)
    out = Path(args.out or "runs/tracking")
    metrics = run_tracking(scenario, out)
    if not args.no_plot and (out / "laps.json").exists():
        from analysis.tracking_report import plot_laps

        plot_laps([out], out / "laps.png")
    wall = metrics.get("wall_time_per_lap_s")
    summary = (
        f"{metrics.get('laps_completed', 0)} laps in "
        f"{metrics.get('sim_time_s', 0.0):.1f} s"
        + (f", {wall:.2f} s wall a lap" if wall else "")
    )
    outcome = {**metrics, "failure": metrics.get("failure_reason")}
    return _report("tracking", outcome, summary, out)
