"""The subcommands of `cdpr-drake`, each a thin layer over the library."""

import json
from pathlib import Path

from cdpr_drake.errors import ConfigError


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
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.set_defaults(func=plant_demo)

    p = sub.add_parser("bench", help="benchmark the plant and print its speed")
    p.add_argument("--json", default=None, help="also write the figures here")
    p.add_argument("--repeat", type=int, default=3)
    p.set_defaults(func=bench)


def _positive(value, field):
    if value is not None and not value > 0:
        raise ConfigError(f"{field}: expected a positive number, got {value}")


def plant_demo(args) -> int:
    from cdpr_drake.plant_demo import PlantDemoConfig, run

    _positive(args.duration, "--duration")
    _positive(args.log_rate, "--log-rate")
    config = PlantDemoConfig(
        robot=args.robot, log_rate_hz=args.log_rate, seed=args.seed
    )
    if args.duration is not None:
        config.duration_s = args.duration
    run_dir = run(config, Path(args.out))
    meta = run_dir.meta
    if not args.no_plot:
        from analysis.plots import plot_plant_demo

        plot_plant_demo(run_dir.path)
    rtf = meta.get("real_time_factor")
    print(
        f"plant-demo: {meta['status']}, {meta['sim_time_s']:.2f} s simulated"
        + (f" at {rtf:.1f}x real time" if rtf else "")
        + f" -> {run_dir.path}"
    )
    return 0 if meta["status"] == "ok" else 1


def bench(args) -> int:
    from cdpr_drake.bench import run_benchmarks

    results = run_benchmarks(repeat=args.repeat)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0
