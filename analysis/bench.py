"""The speed benchmarks (`make bench`): every speed figure and target, on this machine.

`run_benchmarks()` (the `cdpr-drake bench` command, `make bench`) measures

- E4, geometric camera, no recording, 8 s: the simulation loop's real-time
  factor, and the whole `cdpr-drake run E4 --camera geometric --no-record
  --duration 8` process (start-up included), timed as a subprocess;
- E4 logging every signal at 500 Hz against the controller's 25 Hz: the
  loop, and the loop with the signals computed from the logs
  (`logging_cost`);
- E4 with the rendered camera, 8 s, no recording: the loop's real-time
  factor; and the rendered camera's cost per frame (render, detection + PnP);
- `cdpr-drake reproduce` as a whole process, geometric and rendered (not
  rendered with quick);
- the floor: one plant derivative evaluation against one of an empty Python
  LeafSystem, both alone in a Simulator, same integrator, same step;
- the peer: the same plant in MuJoCo (spatial tendons with a spring dead band
  `springlength="0 L"`, rest lengths, stiffness EA/L and taut-only damping
  set before every step from the same length profile), same fixed step;
- the robot as built: the plant's derivative with swivel pulleys and with
  heavy sagging cables against the straight-cable plant (`as_built_cost`);
- the cost of the Meshcat recording (visualizer.measure_recording_cost);
- the example sweep on 1 and 2 local workers: samples per minute over the
  sample phase, and the fixed cost before the first sample
  (`sweep_scaling`);
- how soon SIGTERM stops `cdpr-drake run`, paced at a millionth of real time
  and unpaced (`stop_latency`).

The machine is shared: the load average is recorded with the figures, and
each figure is the best of `repeat` runs.
"""

import contextlib
import dataclasses
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from cdpr_drake.assembly.plant_demo import (
    DURATION_S,
    default_simulator_config,
    initial_pose,
    scripted_length_profile,
)
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.robot import load_robot
from cdpr_drake.simulation.plant_demo import simulate_plant_only
from cdpr_drake.simulation.run_dir import versions
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.visualizer import DEFAULT_RECORDING_FPS, make_meshcat


@dataclasses.dataclass
class RecordingCost:
    """Wall times (s, best of `repeat`) of the plant demo with and without
    the recording. `run` is the whole `plant_demo.run` (Meshcat start, the
    simulation and writing recording.html); `sim` is the simulation loop
    alone (meta.json's wall_time_s), whose difference is the per-frame cost.
    `meshcat_start_s` and `static_html_s` are the fixed costs, timed apart:
    starting a Meshcat server and Meshcat.StaticHtml() of an empty scene."""

    duration_s: float
    frames_per_second: float
    repeat: int
    run_no_record_s: float
    run_record_s: float
    sim_no_record_s: float
    sim_record_s: float
    meshcat_start_s: float
    static_html_s: float
    recording_bytes: int

    @property
    def run_overhead(self) -> float:
        return self.run_record_s / self.run_no_record_s - 1.0

    @property
    def sim_overhead(self) -> float:
        return self.sim_record_s / self.sim_no_record_s - 1.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self) | dict(
            run_overhead=self.run_overhead, sim_overhead=self.sim_overhead
        )

    def summary(self) -> str:
        return (
            f"recording at {self.frames_per_second:g} fps, "
            f"{self.duration_s:g} s plant demo: run {self.run_no_record_s:.3f} s → "
            f"{self.run_record_s:.3f} s (+{100 * self.run_overhead:.0f} %), "
            f"simulation loop {self.sim_no_record_s:.3f} s → {self.sim_record_s:.3f} s "
            f"(+{100 * self.sim_overhead:.0f} %); fixed: Meshcat start "
            f"{self.meshcat_start_s:.3f} s, StaticHtml {self.static_html_s:.3f} s; "
            f"recording.html {self.recording_bytes / 1e6:.1f} MB"
        )


def measure_recording_cost(repeat: int = 3, duration_s: float | None = None):
    """Times the plant demo with record on and off, alternately (
    recording must cost ≤ 30 % of a run's wall time). Returns a
    RecordingCost."""
    from cdpr_drake.assembly.plant_demo import PlantDemoConfig
    from cdpr_drake.simulation.plant_demo import run

    config = PlantDemoConfig()
    if duration_s is not None:
        config.duration_s = duration_s
    best = {}
    size = 0
    start_s, html_s = np.inf, np.inf
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeat):
            for record in (False, True):
                out = Path(tmp) / f"{record}-{k}"
                start = time.perf_counter()
                run_dir = run(dataclasses.replace(config, record=record), out)
                wall = time.perf_counter() - start
                sim = run_dir.meta["wall_time_s"]
                old = best.get(record, (np.inf, np.inf))
                best[record] = (min(old[0], wall), min(old[1], sim))
                if record:
                    size = (out / "recording.html").stat().st_size
            start = time.perf_counter()
            meshcat = make_meshcat()
            middle = time.perf_counter()
            meshcat.StaticHtml()
            end = time.perf_counter()
            del meshcat
            start_s, html_s = min(start_s, middle - start), min(html_s, end - middle)
    return RecordingCost(
        duration_s=config.duration_s,
        frames_per_second=DEFAULT_RECORDING_FPS,
        repeat=repeat,
        run_no_record_s=best[False][0],
        run_record_s=best[True][0],
        sim_no_record_s=best[False][1],
        sim_record_s=best[True][1],
        meshcat_start_s=start_s,
        static_html_s=html_s,
        recording_bytes=size,
    )


# The speed targets: (figure, comparison, bound).
TARGETS = {
    # 1.4 times the real-time factor of the round before, on the same machine.
    "e4_geometric_loop_rtf": (">=", 50.0),
    "e4_geometric_process_s": ("<=", 3.0),
    # E4's loop logging every signal at 500 Hz against the same at 25 Hz.
    "logging_500hz_ratio": ("<=", 1.2),
    "e4_rendered_rtf": (">=", 2.0),
    "reproduce_geometric_process_s": ("<=", 20.0),
    "reproduce_rendered_process_s": ("<=", 60.0),
    "floor_ratio": ("<=", 3.0),
    "mujoco_ratio": ("<=", 5.0),
    # E4's loop against the same controller by hand around MuJoCo, and how
    # far apart their trajectories are.
    "closed_loop_peer_ratio": ("<=", 0.7),
    "closed_loop_peer_error_mm": ("<=", 2.0),
    # The camera: rendering plus detection and PnP of one frame.
    "camera_frame_ms": ("<=", 15.0),
    # The robot as built: the plant's derivative with swivel pulleys, and with
    # heavy cables, against the straight-cable plant's, in the same Simulator.
    "as_built_pulleys_ratio": ("<=", 1.3),
    "as_built_sag_ratio": ("<=", 2.0),
    # The example sweep: samples per minute over the sample phase on 2 local
    # workers against 1, and the time before its first sample starts.
    "sweep_scaling": (">=", 1.8),
    "sweep_fixed_cost_s": ("<=", 3.0),
    # SIGTERM to a stopped run, its files written, whatever its pacing.
    "stop_latency_s": ("<=", 1.0),
    # Against another checkout (bench --against, the commit before this
    # round): E4's loop and a tracking lap with TCA, as fast as this many
    # times, in paired runs on the same machine.
    "e4_loop_vs_before": (">=", 1.4),
    "tracking_lap_vs_before": (">=", 1.8),
}


E4_DURATION_S = 8.0


# The fixed step of the floor and peer comparisons: the plant's cable mode is
# about 100 rad/s, so 2 ms is accurate (measured when the plant was written).
PEER_STEP_S = 0.002


class _EmptyContinuous(DiscreteLeafSystem):
    """The floor: a Python LeafSystem with 13 continuous states (as many as
    the plant) whose derivative does nothing."""

    def __init__(self, n=13):
        super().__init__()
        self.DeclareContinuousState(n)

    def DoCalcTimeDerivatives(self, context, derivatives):
        pass


def machine() -> dict:
    v = versions()
    try:
        import mujoco

        v["mujoco"] = mujoco.__version__
    except ImportError:
        v["mujoco"] = None
    return {
        "system": platform.platform(),
        "processor": _cpu_name(),
        "cpus": os.cpu_count(),
        "load_average_1_5_15": list(os.getloadavg()),
        "versions": v,
    }


def _cpu_name() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def e4_loop(camera: str = "geometric", duration: float = E4_DURATION_S, repeat=3):
    """The E4 simulation loop (closed_loop.simulate's wall_time_s, which
    excludes building the diagram and settling), best of `repeat`."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import simulate

    best = None
    for _ in range(repeat):
        scenario = load_scenario(
            "E4", [f"camera.mode={camera}", "record=false", f"duration_s={duration}"]
        )
        _, outcome, _ = simulate(scenario)
        if outcome["status"] != "ok":
            raise RuntimeError(f"E4 {camera}: {outcome['failure']}")
        if best is None or outcome["wall_time_s"] < best["wall_time_s"]:
            best = outcome
    s = scenario.simulator
    return {
        "sim_time_s": best["sim_time_s"],
        "loop_wall_s": best["wall_time_s"],
        "rtf": best["sim_time_s"] / best["wall_time_s"],
        "derivative_evaluations": best["num_derivative_evaluations"],
        "integrator": f"{s.integration_scheme}, accuracy {s.accuracy:g}, "
        f"max step {1e3 * s.max_step_size:g} ms",
    }


LOG_RATE_HZ = 500.0  # the rate that shows Fig. 6's tension chattering


def logging_cost(duration: float = E4_DURATION_S, repeat: int = 3) -> dict:
    """E4 (geometric camera) logging every signal at LOG_RATE_HZ against the
    controller's 25 Hz, best of `repeat` each, taken in turns: the loop
    (outcome wall_time_s), and the loop with the signals computed from the
    logs at the end (the sink's close: the samples between steps, the
    tensions, Π's eigenvalue at every sample), with the integrator's
    derivative evaluations of each."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import setup_run
    from cdpr_drake.simulation.harness import simulate_to_outcome

    best = {}
    for _ in range(repeat):
        for rate in (None, LOG_RATE_HZ):
            overrides = ["camera.mode=geometric", "record=false"]
            overrides.append(f"duration_s={duration}")
            if rate is not None:
                overrides.append(f"log_rate_hz={rate}")
            setup, _ = setup_run(load_scenario("E4", overrides))
            start = time.perf_counter()
            outcome, signals = simulate_to_outcome(setup)
            whole = time.perf_counter() - start
            if outcome.status != "ok":
                raise RuntimeError(f"E4 logging at {rate}: {outcome.failure}")
            b = best.setdefault(rate, {"loop_s": np.inf, "with_signals_s": np.inf})
            b["loop_s"] = min(b["loop_s"], outcome.wall_time_s)
            b["with_signals_s"] = min(b["with_signals_s"], whole)
            b["samples"] = len(signals["t"])
            b["derivative_evaluations"] = outcome.num_derivative_evaluations
    base, fine = best[None], best[LOG_RATE_HZ]
    return {
        "sim_time_s": duration,
        "rate_hz": LOG_RATE_HZ,
        "base": base,
        "fine": fine,
        "logging_500hz_ratio": fine["loop_s"] / base["loop_s"],
        "with_signals_ratio": fine["with_signals_s"] / base["with_signals_s"],
    }


SWEEP_SPEC = "e4_kc_slack"  # the example sweep


def sweep_scaling(spec=None) -> dict:
    """The example sweep (analysis/sweeps/SWEEP_SPEC, or the SweepSpec
    `spec`) on 1 and then 2 local worker processes, each into a fresh
    folder: samples per minute over the sample phase (sweep.json: the first
    sample started to the last finished), their ratio, and the fixed cost
    before the first sample (worker start-up included), from the sweep's
    start."""
    from analysis.sweep import load_spec, spec_path, sweep

    spec = spec or load_spec(spec_path(SWEEP_SPEC))
    r = {"spec": spec.name}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            rows = sweep(spec, Path(tmp) / "sweep", workers=workers, plots=False)
            whole = time.perf_counter() - start
            meta = json.loads((Path(tmp) / "sweep" / "sweep.json").read_text())
        phase = meta["last_sample_finished_s"] - meta["first_sample_started_s"]
        ok = sum(row["status"] == "ok" for row in rows)
        r[f"workers_{workers}"] = {
            "samples": len(rows),
            "ok": ok,
            "sample_phase_s": phase,
            "samples_per_min": 60.0 * len(rows) / phase,
            "fixed_cost_s": meta["first_sample_started_s"],
            "whole_s": whole,
        }
    one, two = r["workers_1"], r["workers_2"]
    r["sweep_scaling"] = two["samples_per_min"] / one["samples_per_min"]
    r["sweep_fixed_cost_s"] = max(one["fixed_cost_s"], two["fixed_cost_s"])
    return r


def _cli() -> list[str]:
    script = Path(sys.executable).with_name("cdpr-drake")
    return [str(script)] if script.exists() else [sys.executable, "-m", "cdpr_drake"]


def process_time(args: list[str], repeat: int = 1) -> float:
    """Best wall time (s) of `cdpr-drake ARGS` as a fresh process."""
    best = np.inf
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = _cli() + [a.replace("{tmp}", tmp) for a in args]
            start = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, cwd=tmp)
            best = min(best, time.perf_counter() - start)
    return best


# E4's loop as a checkout's own benchmark measures it (e4_loop: best of 3
# in one process, warm), whichever of the two layouts this project has had.
_E4_LOOP_SCRIPT = f"""
try:
    from analysis.bench import e4_loop
except ImportError:
    from cdpr_drake.bench import e4_loop
print(e4_loop("geometric", {E4_DURATION_S!r}, 3)["loop_wall_s"])
"""

# A tracking lap with TCA: a two-lap run's wall_time_per_lap_s (meta.json).
_TRACKING_ARGS = ["tracking", "--laps", "2", "--no-plot", "--out", "tracking"]


def other_checkout_python(folder) -> Path:
    """The Python of the checkout at `folder` (its .venv, from `make venv`
    there), or ConfigError naming --against."""
    folder = Path(folder)
    python = folder / ".venv" / "bin" / "python"
    if not (python.exists() and (folder / ".venv" / "bin" / "cdpr-drake").exists()):
        raise ConfigError(
            f"--against: expected a checkout of cdpr_drake with its .venv "
            f"(run `make venv` in it), got {folder}"
        )
    return python


def _e4_loop_in(python: Path, root: Path) -> float:
    done = subprocess.run(
        [str(python), "-c", _E4_LOOP_SCRIPT],
        check=True,
        capture_output=True,
        text=True,
        cwd=root,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    return float(done.stdout.split()[-1])


def _tracking_lap_in(python: Path, root: Path) -> float:
    cli = python.with_name("cdpr-drake")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [str(cli), *_TRACKING_ARGS], check=True, capture_output=True, cwd=tmp
        )
        meta = json.loads((Path(tmp) / "tracking" / "meta.json").read_text())
    return float(meta["wall_time_per_lap_s"])


def against(folder, repeat: int = 3) -> dict:
    """This checkout against the one at `folder`, alternately, `repeat`
    times each, every measurement a fresh process: E4's loop (geometric,
    default logging; each checkout's e4_loop, the best of 3 warm runs)
    and a tracking lap with TCA (a two-lap run's wall_time_per_lap_s).
    Returns per figure the times of both, the median of the pairs' ratios
    (theirs over ours: above 1, this checkout is faster; the figure the
    target reads) and the ratio of the best times. Pairs, because the two
    runs of a pair follow each other within seconds and a shared machine's
    speed moves in phases longer than that (seen here: 1.4x between phases),
    so a pair's two runs meet the same phase, where a median or a best of
    each side falls in whichever phase it happened to meet."""
    folder = Path(folder).resolve()
    sides = {
        "before": (other_checkout_python(folder), folder),
        "now": (Path(sys.executable), Path(__file__).resolve().parents[1]),
    }
    out = {"against": str(folder)}
    for name, measure in (("e4_loop", _e4_loop_in), ("tracking_lap", _tracking_lap_in)):
        times = {"before": [], "now": []}
        for _ in range(repeat):
            for who, (python, root) in sides.items():
                times[who].append(measure(python, root))
        pairs = [b / n for b, n in zip(times["before"], times["now"], strict=True)]
        out[name] = {
            **{f"{w}_s": t for w, t in times.items()},
            "ratio": statistics.median(pairs),
            "best_ratio": min(times["before"]) / min(times["now"]),
        }
    out["e4_loop_vs_before"] = out["e4_loop"]["ratio"]
    out["tracking_lap_vs_before"] = out["tracking_lap"]["ratio"]
    return out


def tracking_lap(repeat: int = 3) -> dict:
    """A one-lap tracking run with TCA (geometric camera, the default
    scenario): the best wall time of its loop, per lap."""
    from cdpr_drake.model.tracking import load_tracking_scenario
    from cdpr_drake.simulation.tracking import simulate_tracking

    best = math.inf
    for _ in range(repeat):
        metrics, _ = simulate_tracking(load_tracking_scenario("tracking", ["laps=1"]))
        if metrics["status"] != "ok":
            raise RuntimeError(f"tracking: {metrics['failure_reason']}")
        best = min(best, metrics["wall_time_per_lap_s"])
    return {"wall_time_per_lap_s": best, "laps_700_min": 700 * best / 60}


def stop_latency(repeat: int = 3) -> dict:
    """Wall times (s, the worst of `repeat`) from SIGTERM, sent once the
    first chunk is on disk, to the end of a `cdpr-drake run E4`: to its
    meta.json saying "interrupted" (the run stopped, its files written:
    `stop_latency_s`) and to the end of its process (`*_exit_s`, Python's
    finalisation of pydrake included). Paced at a millionth of real time
    (0.2 s simulated, which Drake's own pacing would sleep through for days,
    deaf to signals) and unpaced (600 s)."""
    import signal

    def stopped(meta_path: Path) -> bool:
        try:
            return json.loads(meta_path.read_text())["status"] != "running"
        except (OSError, ValueError, KeyError):
            return False

    cases = {
        "paced": ["0.2", "--set", "simulator.target_realtime_rate=1.0e-6"],
        "unpaced": ["600"],
    }
    worst = {}
    for name, extra in cases.items():
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "E4"
                args = ["run", "E4", "--no-record", "--duration", *extra]
                p = subprocess.Popen(
                    _cli() + args + ["--out", str(out)],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    cwd=tmp,
                )
                while not (out / "signals" / "chunk_00000.npz").exists():
                    if p.poll() is not None:
                        raise RuntimeError(f"stop latency: {name} run ended early")
                    time.sleep(0.02)
                start = time.perf_counter()
                p.send_signal(signal.SIGTERM)
                stop = None
                while p.poll() is None:
                    if stop is None and stopped(out / "meta.json"):
                        stop = time.perf_counter() - start
                    time.sleep(0.005)
                end = time.perf_counter() - start
                for key, value in ((f"{name}_s", stop or end), (f"{name}_exit_s", end)):
                    worst[key] = max(worst.get(key, 0.0), value)
    worst["stop_latency_s"] = max(worst["paced_s"], worst["unpaced_s"])
    return worst


def _in_simulator_us(system, context_setup, duration=2.0, step=PEER_STEP_S):
    """µs per derivative evaluation of `system` alone in a Simulator with a
    fixed-step RK3, including the Simulator's own work per evaluation."""
    simulator = Simulator(system)
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta3",
            max_step_size=step,
            use_error_control=False,
        ),
        simulator,
    )
    context_setup(simulator.get_mutable_context())
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    return 1e6 * wall / simulator.get_integrator().get_num_derivative_evaluations()


def _direct_us(system, context, n=5000) -> float:
    derivatives = system.AllocateTimeDerivatives()
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(n):
            system.CalcTimeDerivatives(context, derivatives)
        best = min(best, (time.perf_counter() - start) / n)
    return 1e6 * best


class _IOOnly(DiscreteLeafSystem):
    """The I/O of a Python-callback plant and nothing else: n continuous
    states and an m-vector input; the derivative reads the state and the
    input (as views) and writes a preallocated vector. No Python LeafSystem
    that computes its derivative from its state and input can be cheaper."""

    def __init__(self, n=13, m=8):
        super().__init__()
        self.DeclareContinuousState(n)
        self.u = self.DeclareVectorInputPort("u", m)
        self._xdot = np.zeros(n)

    def DoCalcTimeDerivatives(self, context, derivatives):
        context.get_continuous_state_vector().value()
        self.u.EvalBasicVector(context).value()
        derivatives.SetFromVector(self._xdot)


@contextlib.contextmanager
def _pure_python():
    """Systems built inside use their Python core (CDPR_DRAKE_PURE_PYTHON)."""
    from cdpr_drake.systems.plant import PURE_PYTHON_ENV

    old = os.environ.get(PURE_PYTHON_ENV)
    os.environ[PURE_PYTHON_ENV] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ[PURE_PYTHON_ENV]
        else:
            os.environ[PURE_PYTHON_ENV] = old


def _both_ways(system, setup, repeat) -> tuple[float, float]:
    """(µs in a Simulator, best of repeat; µs by direct calls)."""
    in_simulator = min(_in_simulator_us(system, setup) for _ in range(repeat))
    context = system.CreateDefaultContext()
    setup(context)
    return in_simulator, _direct_us(system, context)


def floor(repeat: int = 3) -> dict:
    """The plant's derivative against an empty LeafSystem's, inside a
    Simulator (the target's figure) and by direct calls (for reference);
    with the core the plant uses (compiled or python), the Python core's
    figures, and the I/O-only reference (_IOOnly), the lower bound of any
    Python-callback plant. The winches likewise, on the demo's lengths and
    a constant command."""
    from cdpr_drake.systems.winches import Winches

    robot = load_robot()
    m = robot.num_cables
    lengths = scripted_length_profile(robot).l[0]

    def plant_setup(plant):
        def setup(context):
            plant.set_state(context, initial_pose())
            plant.cable_length_input.FixValue(context, lengths)

        return setup

    def winch_setup(winches):
        def setup(context):
            winches.set_lengths(context, lengths)
            winches.cable_velocity_command_input.FixValue(context, np.full(m, 0.01))

        return setup

    plant = CablePlant(robot)
    winches = Winches.from_robot(robot)
    with _pure_python():
        py_plant = CablePlant(robot)
        py_winches = Winches.from_robot(robot)
    n_winch = winches.num_continuous_states()
    empty = _EmptyContinuous()
    io_only = _IOOnly(13, m)
    io_winch = _IOOnly(n_winch, m)

    def fix_u(system):
        return lambda context: system.u.FixValue(context, np.zeros(m))

    plant_us, direct_plant = _both_ways(plant, plant_setup(plant), repeat)
    py_us, py_direct = _both_ways(py_plant, plant_setup(py_plant), repeat)
    winch_us, winch_direct = _both_ways(winches, winch_setup(winches), repeat)
    py_winch_us, py_winch_direct = _both_ways(
        py_winches, winch_setup(py_winches), repeat
    )
    empty_us, direct_empty = _both_ways(empty, lambda c: None, repeat)
    io_us, io_direct = _both_ways(io_only, fix_u(io_only), repeat)
    io_winch_us, io_winch_direct = _both_ways(io_winch, fix_u(io_winch), repeat)
    return {
        "plant_core": plant.core,
        "plant_in_simulator_us": plant_us,
        "empty_in_simulator_us": empty_us,
        "floor_ratio": plant_us / empty_us,
        "plant_direct_us": direct_plant,
        "empty_direct_us": direct_empty,
        "direct_ratio": direct_plant / direct_empty,
        "io_only_inputs": m,
        "io_only_in_simulator_us": io_us,
        "io_only_ratio": io_us / empty_us,
        "io_only_direct_us": io_direct,
        "plant_over_io_only": plant_us / io_us,
        "python_plant_in_simulator_us": py_us,
        "python_plant_direct_us": py_direct,
        "winches_core": winches.core,
        "winches_states": n_winch,
        "winches_in_simulator_us": winch_us,
        "winches_direct_us": winch_direct,
        "python_winches_in_simulator_us": py_winch_us,
        "python_winches_direct_us": py_winch_direct,
        "winches_io_only_in_simulator_us": io_winch_us,
        "winches_io_only_direct_us": io_winch_direct,
    }


def as_built_cost(repeat: int = 3) -> dict:
    """µs per derivative of the plant inside a Simulator (floor's: RK3 at a
    fixed PEER_STEP_S) on ACROBOT swinging about the demo's start: the
    straight-cable plant (the paper's law), the robot-as-built law on the
    same robot (point pulleys, massless cables), with 15 mm swivel pulleys,
    with 2.5 g/m cables (sagging catenaries, Newton warm-started) and with
    both. The lengths hold the platform there (cables.lengths_for_tensions)
    and it starts with a twist, so that every cable's span moves. The
    variants are timed in turn, best of `repeat` each."""
    from cdpr_drake.model.cables import lengths_for_tensions
    from cdpr_drake.model.kinematics import static_tensions

    robot = load_robot()
    X_WP0 = initial_pose(robot)
    V_WP_W = np.array([0.2, -0.1, 0.1, 0.05, 0.03, -0.02])
    pulleys = dict(pulley_radius_m=[0.015], pulley_axis_W=[[0.0, 0.0, 1.0]])
    sag = dict(cable_mass_per_length_kg_per_m=[0.0025])
    variants = {
        "straight": (robot, None),
        "as_built_law": (robot, True),
        "pulleys": (robot.with_changes(**pulleys), None),
        "sag": (robot.with_changes(**sag), None),
        "pulleys_and_sag": (robot.with_changes(**pulleys, **sag), None),
    }
    tau = static_tensions(robot, X_WP0, tau_min=1.0)

    def setup_for(plant, built):
        lengths = lengths_for_tensions(built, X_WP0, tau)

        def setup(context):
            plant.set_state(context, X_WP0, V_WP_W)
            plant.cable_length_input.FixValue(context, lengths)

        return setup

    best = dict.fromkeys(variants, math.inf)
    for _ in range(repeat):
        for name, (built, as_built) in variants.items():
            plant = CablePlant(built, as_built=as_built)
            us = _in_simulator_us(plant, setup_for(plant, built))
            best[name] = min(best[name], us)
    out = {f"{name}_us": us for name, us in best.items()}
    out["core"] = CablePlant(variants["sag"][0]).core
    out["as_built_pulleys_ratio"] = best["pulleys"] / best["straight"]
    out["as_built_sag_ratio"] = best["sag"] / best["straight"]
    out["as_built_both_ratio"] = best["pulleys_and_sag"] / best["straight"]
    return out


def plant_alone(repeat: int = 3) -> dict:
    """The plant on the scripted profile with its default (error-controlled)
    integrator, as in the plant demo."""
    robot = load_robot()
    profile = scripted_length_profile(robot)
    walls = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulator, _ = simulate_plant_only(
            robot, profile, DURATION_S, default_simulator_config()
        )
        walls.append(time.perf_counter() - start)
    return {
        "sim_time_s": DURATION_S,
        "wall_s": min(walls),
        "rtf": DURATION_S / min(walls),
        "derivative_evaluations": (
            simulator.get_integrator().get_num_derivative_evaluations()
        ),
        "integrator": "runge_kutta3, accuracy 1e-4, max step 10 ms",
    }


SAMPLE_PERIOD_S = 0.1  # where the peer trajectories are compared


def _drake_samples(robot, profile, config) -> np.ndarray:
    """Poses [p (3), quat (4)] every SAMPLE_PERIOD_S of the plant alone."""
    from cdpr_drake.assembly.plant_demo import make_plant_only_diagram

    diagram, plant = make_plant_only_diagram(robot, profile)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config, simulator)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.set_state(context, initial_pose())
    simulator.Initialize()
    rows = []
    for t in _sample_times():
        simulator.AdvanceTo(t)
        x = context.get_continuous_state_vector().CopyToVector()
        rows.append(np.concatenate([x[4:7], x[0:4] / np.linalg.norm(x[0:4])]))
    return np.array(rows)


def _sample_times() -> np.ndarray:
    n = int(round(DURATION_S / SAMPLE_PERIOD_S))
    return SAMPLE_PERIOD_S * np.arange(1, n + 1)


def trajectory_error(a, b) -> tuple[float, float]:
    """Largest (position error m, rotation error deg) between pose samples."""
    dp = np.linalg.norm(a[:, 0:3] - b[:, 0:3], axis=1).max()
    dots = np.abs(np.sum(a[:, 3:7] * b[:, 3:7], axis=1)).clip(0.0, 1.0)
    return float(dp), float(np.degrees(2 * np.arccos(dots)).max())


def mujoco_model_xml(robot, X_WP0, lengths0, step: float) -> str:
    """The plant as MJCF: one free body with the robot's mass and inertia,
    and one spatial tendon per cable from exit point A_i to anchor B_i whose
    spring has the dead band [0, l_i], i.e. pulls only when stretched."""
    from cdpr_drake.model.kinematics import GRAVITY_W

    q = X_WP0.rotation().ToQuaternion()
    I = robot.I_Scm_P
    sites_A = "".join(
        f'<site name="A{i}" pos="{a[0]} {a[1]} {a[2]}"/>'
        for i, a in enumerate(robot.p_WA)
    )
    sites_B = "".join(
        f'<site name="B{i}" pos="{b[0]} {b[1]} {b[2]}"/>'
        for i, b in enumerate(robot.p_PB)
    )
    tendons = "".join(
        f'<spatial name="C{i}" stiffness="{robot.EA[i] / li}" '
        f'damping="{robot.damping[i]}" springlength="0 {li}">'
        f'<site site="A{i}"/><site site="B{i}"/></spatial>'
        for i, li in enumerate(lengths0)
    )
    p, c, g = X_WP0.translation(), robot.p_PScm, GRAVITY_W
    return f"""<mujoco>
  <option timestep="{step}" integrator="RK4" gravity="{g[0]} {g[1]} {g[2]}">
    <flag contact="disable"/>
  </option>
  <worldbody>{sites_A}
    <body name="P" pos="{p[0]} {p[1]} {p[2]}" quat="{q.w()} {q.x()} {q.y()} {q.z()}">
      <freejoint/>
      <inertial pos="{c[0]} {c[1]} {c[2]}" mass="{robot.mass}"
        fullinertia="{I[0, 0]} {I[1, 1]} {I[2, 2]} {I[0, 1]} {I[0, 2]} {I[1, 2]}"/>
      {sites_B}
    </body>
  </worldbody>
  <tendon>{tendons}</tendon>
</mujoco>"""


def mujoco_plant(robot, profile, duration: float, step: float):
    """Steps the MuJoCo plant on the profile; returns (wall s, pose samples
    [p, quat] every SAMPLE_PERIOD_S).
    Before each step the rest lengths l(t), the stiffnesses EA/l and the
    damping (only on cables that were taut) are set from the profile."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        mujoco_model_xml(robot, initial_pose(), profile.l[0], step)
    )
    data = mujoco.MjData(model)
    n = int(round(duration / step))
    t = np.arange(n) * step
    L = np.stack([np.interp(t, profile.t, col) for col in profile.l.T], axis=1)
    K = robot.EA / L
    c = robot.damping
    lengthspring, stiffness, damping = (
        model.tendon_lengthspring,
        model.tendon_stiffness,
        model.tendon_damping,
    )
    every = int(round(SAMPLE_PERIOD_S / step))
    samples = np.empty((n // every, 7))
    mujoco.mj_forward(model, data)
    start = time.perf_counter()
    for k in range(n):
        lengthspring[:, 1] = L[k]
        stiffness[:] = K[k]
        damping[:] = np.where(data.ten_length > L[k], c, 0.0)
        mujoco.mj_step(model, data)
        if (k + 1) % every == 0:
            samples[(k + 1) // every - 1] = data.qpos[0:7]
    wall = time.perf_counter() - start
    samples[:, 3:7] /= np.linalg.norm(samples[:, 3:7], axis=1, keepdims=True)
    return wall, samples


def mujoco_peer(repeat: int = 3, step: float = PEER_STEP_S) -> dict:
    """Drake's plant and MuJoCo's on the same profile and the same fixed step
    (Drake RK3, MuJoCo RK4), and how far each trajectory is from a tight
    Drake reference (RK5, accuracy 1e-10), sampled every 0.1 s."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return {
            "skipped": "MuJoCo is not installed (pip install -e '.[bench]'): "
            "no peer comparison"
        }
    robot = load_robot()
    profile = scripted_length_profile(robot)
    fixed = SimulatorConfig(
        integration_scheme="runge_kutta3", max_step_size=step, use_error_control=False
    )
    drake_walls = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulate_plant_only(robot, profile, DURATION_S, fixed)
        drake_walls.append(time.perf_counter() - start)
    reference = SimulatorConfig(
        integration_scheme="runge_kutta5", accuracy=1e-10, max_step_size=step
    )
    ref = _drake_samples(robot, profile, reference)
    runs = [mujoco_plant(robot, profile, DURATION_S, step) for _ in range(repeat)]
    mj_wall = min(r[0] for r in runs)
    drake_wall = min(drake_walls)
    d_err = trajectory_error(_drake_samples(robot, profile, fixed), ref)
    m_err = trajectory_error(runs[0][1], ref)
    return {
        "step_s": step,
        "sim_time_s": DURATION_S,
        "drake_wall_s": drake_wall,
        "drake_rtf": DURATION_S / drake_wall,
        "mujoco_wall_s": mj_wall,
        "mujoco_rtf": DURATION_S / mj_wall,
        "mujoco_ratio": drake_wall / mj_wall,
        "drake_max_error_mm_deg": [1e3 * d_err[0], d_err[1]],
        "mujoco_max_error_mm_deg": [1e3 * m_err[0], m_err[1]],
        "drake": "runge_kutta3, fixed step",
        "mujoco": "RK4, fixed step, from a Python loop",
    }


# --- the closed loop against a hand-written one ------------------------------------


# The closed-loop peer's MuJoCo step (s), as a user would pick: stiff cables,
# RK4.
CLOSED_LOOP_PEER_STEP_S = 0.001


def _steps(seconds: float, step: float, what: str) -> int:
    n = round(seconds / step)
    if n < 1 or abs(n * step - seconds) > 1e-9 * max(1.0, seconds):
        raise ValueError(f"{what}: {seconds} s is not a whole number of {step} s steps")
    return n


def closed_loop_peer_run(scenario, step: float = CLOSED_LOOP_PEER_STEP_S):
    """E4's controller written by hand around MuJoCo's plant: what a user
    would write instead of the diagram. Returns (loop wall s, loop CPU s,
    poses (N, 7) [p_WP, quat_WP] at every control instant k T, as logged by
    the diagram).

    The same start as the diagram's (the true robot settled on the initial
    lengths), the same models (the true robot in MuJoCo, the nominal one and
    the nominal camera mount in the controller) and the controller's pure
    functions at the diagram's rates and latencies: at t_k = k T the camera's
    frame is the true X_CT; at t_k + latency the pose estimate integrates the
    last twist (control.se3_exp), and the law takes the features
    (features.features_from_pose), L̂_s⁻¹ (features.interaction_matrix_inverse),
    eq. 2, the adjoint (control.adjoint_matrix) and the Jacobian
    (kinematics.jacobian) at the estimate; the tensions are read every
    tension period (with the sensors' calibration bias, a constant) and the
    TCA (tca.tension_correction) acts latency/2 later. Every `step` the
    first-order winches are integrated exactly over the step for the held
    command (their acceleration limit as constant acceleration), the
    tendons' rest lengths, stiffnesses EA/l and taut-only damping are set at
    the middle of the step, and MuJoCo takes one RK4 step. No camera model,
    no PnP, no sensor noise: the diagram does those on top."""
    import mujoco

    from cdpr_drake.assembly.closed_loop import (
        desired_features,
        initial_lengths,
        settled_state,
    )
    from cdpr_drake.model.control import (
        TWIST_SWAP,
        adjoint_matrix,
        quaternion_product,
        rotation_from_theta_u,
        se3_exp,
    )
    from cdpr_drake.model.features import (
        drake_twist,
        features_from_pose,
        interaction_matrix_inverse,
    )
    from cdpr_drake.model.kinematics import jacobian
    from cdpr_drake.model.scenario import make_models
    from cdpr_drake.model.tca import tension_correction
    from cdpr_drake.systems.plant import pose_from_state
    from cdpr_drake.systems.sensors import TensionSensors

    scenario.validate()
    models = make_models(scenario)
    true, nominal = models.true_robot, models.nominal_robot
    l0 = initial_lengths(scenario, true)
    x0 = settled_state(scenario, true, l0)
    n_control = _steps(scenario.control_period, step, "control period")
    n_tension = _steps(scenario.tension_period, step, "tension period")
    n_latency = _steps(scenario.latency_s, step, "latency_s")
    n_half = _steps(scenario.latency_s / 2, step, "latency_s / 2")
    n_total = _steps(scenario.duration_s, step, "duration_s")
    X_PC = models.true_X_PC
    X_WT = scenario.camera.X_WT_transform()
    X_CdT = scenario.camera.X_CdT_transform()
    s_star = desired_features(scenario)
    A_d = TWIST_SWAP @ adjoint_matrix(models.nominal_X_PC) @ TWIST_SWAP
    lam, T = scenario.lambda_gain, scenario.control_period
    tau_t, k_c, tca_on = (
        scenario.tca.tau_threshold_N,
        scenario.tca.k_c,
        scenario.tca_active,
    )
    bias = TensionSensors.from_robot(
        true, scenario.tension_period, scenario.seed, scenario.ideal
    ).bias
    w = true.winch
    v_max, a_max = w.max_velocity_m_per_s, w.max_acceleration_m_per_s2
    T_w = w.time_constant_s
    decay = math.exp(-step / T_w)
    EA, c = true.EA, true.damping

    model = mujoco.MjModel.from_xml_string(
        mujoco_model_xml(true, pose_from_state(x0), l0, step)
    )
    data = mujoco.MjData(model)
    data.qpos[0:3] = x0[4:7]
    data.qpos[3:7] = x0[0:4] / np.linalg.norm(x0[0:4])
    mujoco.mj_forward(model, data)
    rest, stiffness, damping = (
        model.tendon_lengthspring,
        model.tendon_stiffness,
        model.tendon_damping,
    )

    def tensions():
        # The tendons at the present state (after a step, data holds the
        # last RK4 stage's).
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_fwdVelocity(model, data)
        d = data.ten_length
        tau = EA / l * (d - l) + c * data.ten_velocity
        return np.where((d > l) & (tau > 0.0), tau, 0.0) + bias

    l, l_dot = l0.copy(), np.zeros(true.num_cables)
    X_hat = scenario.initial_pose.to_rigid_transform("initial_pose")
    V_P = np.zeros(6)
    command_vs = correction = np.zeros(true.num_cables)
    X_CT = tau_m = u = None
    changed, limited = True, False
    half_gain, gap_gain = 0.5 * step, T_w * (1.0 - decay)
    poses = np.empty((n_total // n_control + 1, 7))
    start, cpu_start = time.perf_counter(), time.process_time()
    for n in range(n_total + 1):
        if n % n_control == 0:
            poses[n // n_control] = data.qpos[0:7]
            q = data.qpos[3:7]
            X_WP = RigidTransform(Quaternion(q / np.linalg.norm(q)), data.qpos[0:3])
            X_CT = (X_WP @ X_PC).inverse() @ X_WT  # the camera's frame
        if n % n_tension == 0:
            tau_m = tensions()
        if tca_on and n % n_tension == n_half:
            correction = tension_correction(tau_m, tau_t, k_c)  # eq. 11
            changed = True
        if n % n_control == n_latency:
            dq, dp = se3_exp(V_P, T)  # the estimate, with the last twist
            R_WP = X_hat.rotation()
            q = np.array(quaternion_product(R_WP.ToQuaternion().wxyz(), dq))
            X_hat = RigidTransform(
                Quaternion(q / np.linalg.norm(q)),
                X_hat.translation() + R_WP.matrix() @ dp,
            )
            s, Z, tu = features_from_pose(X_CT, X_CdT)
            L_inv = interaction_matrix_inverse(rotation_from_theta_u(tu), s[3], s[4], Z)
            V_P = A_d @ drake_twist(-lam * (L_inv @ (s - s_star)))  # eq. 2-3
            command_vs = jacobian(nominal, X_hat) @ V_P  # eq. 5
            changed = True
        if n == n_total:
            break
        if changed:  # a new command: the winches' target and its step
            u = np.clip(command_vs + correction, -v_max, v_max)
            u_step = step * u
            changed = False
            # Under a held command |l̇ − u| only shrinks: one check will do
            # until the limit is reached.
            limited = bool(np.any(np.abs(l_dot - u) > a_max * T_w))
        l_start = l
        gap = l_dot - u
        if limited:  # the acceleration limit: constant acceleration
            a = np.clip(-gap / T_w, -a_max, a_max)
            l = l + step * l_dot + half_gain * step * a
            l_dot = l_dot + step * a
            limited = bool(np.any(np.abs(l_dot - u) > a_max * T_w))
        else:  # exact over the step for the held command
            l = l + u_step + gap * gap_gain
            l_dot = u + gap * decay
        l_mid = 0.5 * (l_start + l)  # second order in the step
        rest[:, 1] = l_mid
        np.divide(EA, l_mid, out=stiffness)
        np.multiply(c, data.ten_length > l_mid, out=damping)
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    poses[:, 3:7] /= np.linalg.norm(poses[:, 3:7], axis=1, keepdims=True)
    return wall, cpu, poses


def closed_loop_peer(repeat: int = 3, duration: float | None = None) -> dict:
    """E4 (geometric camera, default logging) through the diagram's loop
    (closed_loop.simulate) and through closed_loop_peer_run, alternately,
    `repeat` times each: the best loop wall time of each, their ratio, and
    how far the two trajectories are apart at the control instants."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return {
            "skipped": "MuJoCo is not installed (pip install -e '.[bench]'): "
            "no closed-loop peer"
        }
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import simulate

    overrides = ["camera.mode=geometric", "record=false"]
    if duration is not None:
        overrides.append(f"duration_s={duration}")
    drake, peer = [], []
    for _ in range(repeat):
        signals, outcome, _ = simulate(load_scenario("E4", overrides))
        if outcome["status"] != "ok":
            raise RuntimeError(f"E4: {outcome['failure']}")
        drake.append((outcome["wall_time_s"], outcome["cpu_time_s"]))
        wall, cpu, poses = closed_loop_peer_run(load_scenario("E4", overrides))
        peer.append((wall, cpu))
    ours = np.column_stack([signals["p_WP"], signals["quat_WP"]])
    n = min(len(ours), len(poses))
    dp, dtheta = trajectory_error(ours[:n], poses[:n])
    drake_wall, peer_wall = min(w for w, _ in drake), min(w for w, _ in peer)
    sim_time = outcome["sim_time_s"]
    return {
        "sim_time_s": sim_time,
        "peer_step_s": CLOSED_LOOP_PEER_STEP_S,
        "drake_wall_s": drake_wall,
        "drake_cpu_s": min(c for _, c in drake),
        "drake_rtf": sim_time / drake_wall,
        "peer_wall_s": peer_wall,
        "peer_cpu_s": min(c for _, c in peer),
        "peer_rtf": sim_time / peer_wall,
        "closed_loop_peer_ratio": drake_wall / peer_wall,
        "closed_loop_peer_error_mm": 1e3 * dp,
        "closed_loop_peer_error_deg": dtheta,
        "samples_compared": int(n),
    }


# --- where the loop's time goes ------------------------------------------------------

# The LeafSystem methods whose callable arguments are a block's callbacks
# (output port calcs, event handlers).
_DECLARES = (
    "DeclareVectorOutputPort",
    "DeclareAbstractOutputPort",
    "DeclarePeriodicDiscreteUpdateEvent",
    "DeclarePeriodicUnrestrictedUpdateEvent",
    "DeclarePeriodicPublishEvent",
    "DeclareInitializationDiscreteUpdateEvent",
    "DeclareInitializationUnrestrictedUpdateEvent",
    "DeclareForcedPublishEvent",
)


class _BlockTimer:
    """Exclusive wall time per block: a callback's time less that of the
    callbacks it caused (an input port's evaluation runs the upstream
    block's output calc inside it)."""

    def __init__(self):
        self.seconds = {}
        self.calls = {}
        self._stack = []

    def wrap(self, fn, name=None):
        def timed(*args, **kwargs):
            who = name or _block_name(fn, args)
            frame = [0.0]
            self._stack.append(frame)
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self._stack.pop()
                if self._stack:
                    self._stack[-1][0] += elapsed
                self.seconds[who] = self.seconds.get(who, 0.0) + elapsed - frame[0]
                self.calls[who] = self.calls.get(who, 0) + 1

        return timed


def _block_name(fn, args) -> str:
    owner = getattr(fn, "__self__", None)
    if owner is None and args and hasattr(args[0], "get_name"):
        owner = args[0]  # an unbound DoCalcTimeDerivatives
    if owner is not None and hasattr(owner, "get_name"):
        return owner.get_name()
    return fn.__qualname__.split(".")[0]  # a closure: its class


@contextlib.contextmanager
def _timed_blocks(timer: _BlockTimer):
    """Within the block, every Python LeafSystem built has its callbacks
    timed by `timer`, and so has the continuous blocks' derivative."""
    from pydrake.systems.framework import LeafSystem

    from cdpr_drake.systems.plant import CablePlant
    from cdpr_drake.systems.winches import Winches

    saved = {name: getattr(LeafSystem, name) for name in _DECLARES}
    derivatives = {cls: cls.DoCalcTimeDerivatives for cls in (CablePlant, Winches)}

    def declaring(declare):
        def declare_timed(self, *args, **kwargs):
            args = [timer.wrap(a) if _is_callback(a) else a for a in args]
            kwargs = {
                k: timer.wrap(v) if _is_callback(v) else v for k, v in kwargs.items()
            }
            return declare(self, *args, **kwargs)

        return declare_timed

    try:
        for name, declare in saved.items():
            setattr(LeafSystem, name, declaring(declare))
        for cls, method in derivatives.items():
            cls.DoCalcTimeDerivatives = timer.wrap(method)
        yield
    finally:
        for name, declare in saved.items():
            setattr(LeafSystem, name, declare)
        for cls, method in derivatives.items():
            cls.DoCalcTimeDerivatives = method


def _is_callback(value) -> bool:
    return callable(value) and not isinstance(value, type)


class _TimedMonitor:
    def __init__(self, monitor, timer):
        self._monitor = monitor
        self._call = timer.wrap(monitor.__call__, "monitor (run harness)")

    def __call__(self, root_context):
        return self._call(root_context)

    def __getattr__(self, name):
        return getattr(self._monitor, name)


def loop_profile(duration: float | None = None) -> dict:
    """Where E4's loop (geometric camera, default logging) spends its wall
    time, block by block: each Fig. 4 block's Python callbacks (output
    ports, updates, derivatives), exclusive of the upstream callbacks they
    caused, the run harness's monitor, and the rest, Drake's own work
    (integrator, events, caches, the C++ systems, the empty derivative of
    every discrete Python block). Timing every callback adds a little to
    the loop, so `loop_wall_s` is a little above e4_loop's."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import setup_run
    from cdpr_drake.simulation.harness import simulate_to_outcome

    overrides = ["camera.mode=geometric", "record=false"]
    if duration is not None:
        overrides.append(f"duration_s={duration}")
    timer = _BlockTimer()
    with _timed_blocks(timer):
        setup, _ = setup_run(load_scenario("E4", overrides))
        if setup.monitor is not None:
            setup.monitor = _TimedMonitor(setup.monitor, timer)
        timer.seconds.clear()
        timer.calls.clear()
        outcome, _ = simulate_to_outcome(setup)
    loop = outcome.wall_time_s
    blocks = {
        name: {"s": s, "calls": timer.calls[name], "share": s / loop}
        for name, s in sorted(timer.seconds.items(), key=lambda kv: -kv[1])
    }
    rest = loop - sum(b["s"] for b in blocks.values())
    return {
        "sim_time_s": outcome.sim_time_s,
        "loop_wall_s": loop,
        "derivative_evaluations": outcome.num_derivative_evaluations,
        "blocks": blocks,
        "drake_s": rest,
        "drake_share": rest / loop,
    }


def camera_frame_costs(frames: int = 20, repeat: int = 1) -> dict:
    """Per-frame cost of the rendered camera: one render of the
    camera's colour image (camera.RenderedCamera, with camera.renderer
    "auto"), and ArUco detection plus solvePnP on it, at poses along the
    first centimetres of E4 (each a new frame, no cache). Each figure is the
    median over the frames, the best of `repeat` passes."""
    import cv2
    from pydrake.systems.framework import DiagramBuilder

    from cdpr_drake.model.camera import CameraConfig
    from cdpr_drake.systems.camera import RENDERER_NAME, add_rendered_camera
    from cdpr_drake.systems.feature_extraction import (
        detect_tag_corners,
        make_detector,
        tag_pose_from_corners,
    )

    config = CameraConfig(mode="rendered")
    builder = DiagramBuilder()
    add_rendered_camera(builder, None, config)
    renderer = builder.GetSubsystemByName("scene_graph").GetRendererTypeName(
        RENDERER_NAME
    )
    pose = builder.GetSubsystemByName("platform_pose_to_geometry")
    sensor = builder.GetSubsystemByName("camera_sensor")
    builder.ExportInput(pose.X_WP_input, "X_WP")
    builder.ExportOutput(sensor.color_image_output_port(), "rgb")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    X0 = initial_pose()
    detector = make_detector()
    render_ms, detect_ms = np.inf, np.inf
    for _ in range(repeat):
        render, detect, found = [], [], 0
        for k in range(frames + 1):
            X = RigidTransform(X0.rotation(), X0.translation() + [0.0005 * k, 0, 0])
            diagram.get_input_port(0).FixValue(context, X)
            start = time.perf_counter()
            image = diagram.get_output_port(0).Eval(context)
            t_render = time.perf_counter() - start
            start = time.perf_counter()
            gray = cv2.cvtColor(image.data, cv2.COLOR_RGBA2GRAY)
            corners = detect_tag_corners(detector, gray, config.tag_id)
            if corners is not None and k > 0:
                found += (
                    tag_pose_from_corners(corners, config.K(), config.tag_size_m)
                    is not None
                )
            t_detect = time.perf_counter() - start
            if k > 0:  # the first frame sets the renderer up
                render.append(t_render)
                detect.append(t_detect)
        render_ms = min(render_ms, float(1e3 * np.median(render)))
        detect_ms = min(detect_ms, float(1e3 * np.median(detect)))
    return {
        "renderer": renderer.split("::")[-1],
        "render_ms": render_ms,
        "detect_pnp_ms": detect_ms,
        "camera_frame_ms": render_ms + detect_ms,
        "frames": frames,
        "frames_with_pose": int(found),
    }


def verdict(name, value) -> str:
    op, bound = TARGETS[name]
    if value is None:
        return "not measured"
    ok = value >= bound if op == ">=" else value <= bound
    return f"{'met' if ok else 'NOT met'} (target {op} {bound:g})"


def run_benchmarks(
    repeat: int = 3, quick: bool = False, stream=print, against_folder=None
) -> dict:
    """Measures every speed figure and prints them with the targets.
    With quick, the rendered `reproduce` (about 20 s) is not timed; with
    against_folder (another checkout, its .venv made), E4's loop and a
    tracking lap are also timed there and here alternately."""
    if against_folder is not None:
        other_checkout_python(against_folder)  # a bad folder fails at once
    r = {"machine": machine()}
    m = r["machine"]
    v = m["versions"]
    stream(f"machine: {m['processor']}, {m['cpus']} cpus, {m['system']}")
    stream(f"load average (1, 5, 15 min): {m['load_average_1_5_15']}")
    stream(
        f"versions: python {v['python']}, drake {v['drake']}, numpy {v['numpy']}, "
        f"scipy {v['scipy']}, mujoco {v['mujoco']}, commit {v['git_commit']}"
    )

    r["e4_geometric"] = g = e4_loop("geometric", E4_DURATION_S, repeat)
    r["e4_geometric_loop_rtf"] = g["rtf"]
    stream(
        f"E4 geometric, {g['sim_time_s']:g} s, no recording: loop "
        f"{g['loop_wall_s']:.2f} s, {g['rtf']:.1f}x real time, "
        f"{g['derivative_evaluations']} derivative evaluations ({g['integrator']}): "
        + verdict("e4_geometric_loop_rtf", g["rtf"])
    )
    run_args = ["run", "E4", "--camera", "geometric", "--no-record"]
    run_args += ["--duration", f"{E4_DURATION_S:g}", "--out", "{tmp}/E4"]
    t = process_time(run_args, repeat=max(1, repeat - 1))
    r["e4_geometric_process_s"] = t
    stream(
        f"`cdpr-drake {' '.join(run_args[:-2])}` as a process: {t:.2f} s: "
        + verdict("e4_geometric_process_s", t)
    )

    r["logging"] = lg = logging_cost(E4_DURATION_S, repeat)
    r["logging_500hz_ratio"] = lg["logging_500hz_ratio"]
    b, f = lg["base"], lg["fine"]
    stream(
        f"E4 geometric logging every signal at {lg['rate_hz']:g} Hz ({f['samples']} "
        f"samples) against 25 Hz ({b['samples']}): loop {f['loop_s']:.3f} s against "
        f"{b['loop_s']:.3f} s ({f['derivative_evaluations']} and "
        f"{b['derivative_evaluations']} derivative evaluations), ratio "
        f"{lg['logging_500hz_ratio']:.2f}: "
        + verdict("logging_500hz_ratio", lg["logging_500hz_ratio"])
    )
    stream(
        f"  with the signals computed from the logs at the end (tensions, Pi's "
        f"eigenvalue at every sample): {f['with_signals_s']:.3f} s against "
        f"{b['with_signals_s']:.3f} s, ratio {lg['with_signals_ratio']:.2f}"
    )

    r["e4_rendered"] = rd = e4_loop("rendered", E4_DURATION_S, max(1, repeat - 1))
    r["e4_rendered_rtf"] = rd["rtf"]
    stream(
        f"E4 rendered, {rd['sim_time_s']:g} s, no recording: loop "
        f"{rd['loop_wall_s']:.2f} s, {rd['rtf']:.2f}x real time: "
        + verdict("e4_rendered_rtf", rd["rtf"])
    )

    r["camera_frame"] = cf = camera_frame_costs(repeat=repeat)
    r["camera_frame_ms"] = cf["camera_frame_ms"]
    stream(
        f"rendered camera ({cf['renderer']}), per frame (median of "
        f"{cf['frames']}, best of {repeat}): render "
        f"{cf['render_ms']:.1f} ms, detection + PnP {cf['detect_pnp_ms']:.1f} ms, "
        f"together {cf['camera_frame_ms']:.1f} ms: "
        + verdict("camera_frame_ms", cf["camera_frame_ms"])
    )

    t = process_time(["reproduce", "--out", "{tmp}/reproduce"])
    r["reproduce_geometric_process_s"] = t
    stream(
        f"`cdpr-drake reproduce` (geometric) as a process: {t:.1f} s: "
        + verdict("reproduce_geometric_process_s", t)
    )
    t = None
    if not quick:
        t = process_time(["reproduce", "--camera", "rendered", "--out", "{tmp}/r"])
    r["reproduce_rendered_process_s"] = t
    stream(
        "`cdpr-drake reproduce --camera rendered` as a process: "
        + (f"{t:.1f} s: " if t is not None else "not measured (bench --quick): ")
        + verdict("reproduce_rendered_process_s", t)
    )

    r["plant_alone"] = p = plant_alone(repeat)
    stream(
        f"plant alone, {p['sim_time_s']:g} s of the scripted profile: "
        f"{p['wall_s']:.3f} s, {p['rtf']:.1f}x real time, "
        f"{p['derivative_evaluations']} derivative evaluations ({p['integrator']})"
    )
    r["floor"] = f = floor(repeat)
    r["floor_ratio"] = f["floor_ratio"]
    stream(
        f"floor, per derivative evaluation inside a Simulator (RK3, fixed "
        f"{1e3 * PEER_STEP_S:g} ms): plant {f['plant_in_simulator_us']:.1f} us, "
        f"empty Python LeafSystem {f['empty_in_simulator_us']:.2f} us, ratio "
        f"{f['floor_ratio']:.1f}: " + verdict("floor_ratio", f["floor_ratio"])
    )
    stream(
        f"  (direct calls: plant {f['plant_direct_us']:.1f} us, empty "
        f"{f['empty_direct_us']:.2f} us, ratio {f['direct_ratio']:.1f})"
    )
    stream(
        f"  plant core: {f['plant_core']}; the Python core "
        f"{f['python_plant_in_simulator_us']:.1f} us "
        f"(direct {f['python_plant_direct_us']:.1f} us)"
    )
    stream(
        f"  I/O only (a Python LeafSystem with 13 states and an input of "
        f"{f['io_only_inputs']} that reads both and writes a preallocated "
        f"derivative, the lower "
        f"bound of any Python-callback plant): {f['io_only_in_simulator_us']:.2f} "
        f"us, ratio {f['io_only_ratio']:.1f} to the empty system; the plant is "
        f"{f['plant_over_io_only']:.2f}x it (direct {f['io_only_direct_us']:.2f} us)"
    )
    stream(
        f"winches ({f['winches_states']} states), per derivative evaluation inside "
        f"the same Simulator: {f['winches_core']} core "
        f"{f['winches_in_simulator_us']:.1f} us, Python core "
        f"{f['python_winches_in_simulator_us']:.1f} us, I/O only "
        f"{f['winches_io_only_in_simulator_us']:.2f} us (direct: "
        f"{f['winches_direct_us']:.1f}, {f['python_winches_direct_us']:.1f}, "
        f"{f['winches_io_only_direct_us']:.2f} us)"
    )
    r["as_built"] = ab = as_built_cost(repeat)
    r["as_built_pulleys_ratio"] = ab["as_built_pulleys_ratio"]
    r["as_built_sag_ratio"] = ab["as_built_sag_ratio"]
    stream(
        f"robot as built, per derivative evaluation inside the same Simulator "
        f"({ab['core']} core): straight cables {ab['straight_us']:.1f} us, the "
        f"as-built law on them {ab['as_built_law_us']:.1f} us, 15 mm pulleys "
        f"{ab['pulleys_us']:.1f} us (ratio {ab['as_built_pulleys_ratio']:.2f}: "
        + verdict("as_built_pulleys_ratio", ab["as_built_pulleys_ratio"])
        + f"), 2.5 g/m sagging cables {ab['sag_us']:.1f} us (ratio "
        f"{ab['as_built_sag_ratio']:.2f}: "
        + verdict("as_built_sag_ratio", ab["as_built_sag_ratio"])
        + f"), both {ab['pulleys_and_sag_us']:.1f} us (ratio "
        f"{ab['as_built_both_ratio']:.2f})"
    )
    r["mujoco"] = mj = mujoco_peer(repeat)
    r["mujoco_ratio"] = mj.get("mujoco_ratio")
    if "skipped" in mj:
        stream(f"MuJoCo peer: skipped: {mj['skipped']}")
    else:
        stream(
            f"MuJoCo peer, {mj['sim_time_s']:g} s of the profile, fixed "
            f"{1e3 * mj['step_s']:g} ms step: Drake {mj['drake_wall_s']:.3f} s "
            f"({mj['drake_rtf']:.0f}x, {mj['drake']}), MuJoCo "
            f"{mj['mujoco_wall_s']:.3f} s ({mj['mujoco_rtf']:.0f}x, {mj['mujoco']}), "
            f"ratio {mj['mujoco_ratio']:.1f}: "
            + verdict("mujoco_ratio", mj["mujoco_ratio"])
        )
        de, me = mj["drake_max_error_mm_deg"], mj["mujoco_max_error_mm_deg"]
        stream(
            f"  largest pose error vs Drake RK5 at 1e-10 (every 0.1 s): Drake "
            f"{de[0]:.3f} mm / "
            f"{de[1]:.4f} deg, MuJoCo {me[0]:.3f} mm / {me[1]:.4f} deg"
        )

    r["closed_loop_peer"] = cl = closed_loop_peer(repeat)
    r["closed_loop_peer_ratio"] = cl.get("closed_loop_peer_ratio")
    r["closed_loop_peer_error_mm"] = cl.get("closed_loop_peer_error_mm")
    if "skipped" in cl:
        stream(f"closed-loop peer: skipped: {cl['skipped']}")
    else:
        stream(
            f"closed-loop peer, E4 {cl['sim_time_s']:g} s (the controller's "
            f"pure functions in a Python loop around MuJoCo, RK4 at "
            f"{1e3 * cl['peer_step_s']:g} ms): diagram loop {cl['drake_wall_s']:.3f} s "
            f"({cl['drake_rtf']:.0f}x), peer {cl['peer_wall_s']:.3f} s "
            f"({cl['peer_rtf']:.0f}x), ratio {cl['closed_loop_peer_ratio']:.2f}: "
            + verdict("closed_loop_peer_ratio", cl["closed_loop_peer_ratio"])
        )
        stream(
            f"  trajectories apart by at most "
            f"{cl['closed_loop_peer_error_mm']:.2f} mm / "
            f"{cl['closed_loop_peer_error_deg']:.3f} deg over "
            f"{cl['samples_compared']} control instants: "
            + verdict("closed_loop_peer_error_mm", cl["closed_loop_peer_error_mm"])
        )

    r["tracking"] = tl = tracking_lap(repeat)
    stream(
        f"tracking, geometric, one 15 s lap with TCA: {tl['wall_time_per_lap_s']:.3f}"
        f" s a lap (700 laps in {tl['laps_700_min']:.1f} min)"
    )
    r["e4_loop_vs_before"] = r["tracking_lap_vs_before"] = None
    if against_folder is not None:
        r["against"] = ag = against(against_folder, repeat)
        r["e4_loop_vs_before"] = ag["e4_loop_vs_before"]
        r["tracking_lap_vs_before"] = ag["tracking_lap_vs_before"]
        for name, label in (
            ("e4_loop", "E4's loop"),
            ("tracking_lap", "a tracking lap"),
        ):
            a = ag[name]
            stream(
                f"{label} against {ag['against']}, alternately ({repeat} each, "
                f"best): {min(a['now_s']):.3f} s here, {min(a['before_s']):.3f} s "
                f"there; median of the pairs' ratios {a['ratio']:.2f}x (of the best "
                f"times {a['best_ratio']:.2f}x): "
                + verdict(f"{name}_vs_before", a["ratio"])
            )
    else:
        stream(
            "against the commit before this round: not measured (bench --against "
            "FOLDER, a checkout of it with its .venv)"
        )

    r["loop_profile"] = lp = loop_profile()
    stream(
        f"where E4's loop goes ({lp['sim_time_s']:g} s, {lp['loop_wall_s']:.3f} s "
        f"with every callback timed), exclusive wall time by block:"
    )
    for name, b in lp["blocks"].items():
        stream(
            f"  {name:24s} {1e3 * b['s']:7.1f} ms  {100 * b['share']:4.1f} %  "
            f"{b['calls']:6d} calls"
        )
    stream(
        f"  {'Drake (integrator, events, caches, C++ systems)':24s} "
        f"{1e3 * lp['drake_s']:7.1f} ms  {100 * lp['drake_share']:4.1f} %"
    )

    r["sweep"] = sw = sweep_scaling()
    r["sweep_scaling"] = sw["sweep_scaling"]
    r["sweep_fixed_cost_s"] = sw["sweep_fixed_cost_s"]
    one, two = sw["workers_1"], sw["workers_2"]
    stream(
        f"sweep {sw['spec']} ({one['samples']} samples, local workers), samples per "
        f"minute over the sample phase: 1 worker {one['samples_per_min']:.0f} "
        f"({one['sample_phase_s']:.1f} s), 2 workers {two['samples_per_min']:.0f} "
        f"({two['sample_phase_s']:.1f} s), ratio {sw['sweep_scaling']:.2f}: "
        + verdict("sweep_scaling", sw["sweep_scaling"])
    )
    stream(
        f"  before the first sample (workers started): {one['fixed_cost_s']:.2f} s "
        f"and {two['fixed_cost_s']:.2f} s: "
        + verdict("sweep_fixed_cost_s", sw["sweep_fixed_cost_s"])
        + f"; whole sweeps {one['whole_s']:.1f} s and {two['whole_s']:.1f} s"
    )

    cost = measure_recording_cost(repeat=max(1, repeat - 1))
    r["recording"] = cost.to_dict()
    stream(
        f"recording cost, plant demo {cost.duration_s:g} s: run "
        f"{cost.run_no_record_s:.2f} s without, {cost.run_record_s:.2f} s with "
        f"(+{100 * cost.run_overhead:.0f} %), loop +{100 * cost.sim_overhead:.0f} %, "
        f"recording.html {cost.recording_bytes / 1e6:.1f} MB"
    )
    r["stop"] = sl = stop_latency(repeat)
    r["stop_latency_s"] = sl["stop_latency_s"]
    stream(
        f"SIGTERM to a stopped `cdpr-drake run E4`, its files written (worst of "
        f"{repeat}): paced at 1e-6x real time {sl['paced_s']:.3f} s, unpaced "
        f"{sl['unpaced_s']:.3f} s; to the end of its process {sl['paced_exit_s']:.2f}"
        f" and {sl['unpaced_exit_s']:.2f} s: "
        + verdict("stop_latency_s", sl["stop_latency_s"])
    )
    r["targets"] = {k: verdict(k, r[k]) for k in TARGETS}
    return r
