"""Parameter studies: `cdpr-drake sweep SPEC.yaml`.

A sweep is data (hardware_sim style): a base scenario, overrides for every
sample, grid axes (dotted scenario keys with value lists, all combinations)
and an optional Monte-Carlo block (n samples per grid point, each with its
own scenario seed and random parameters, all drawn from the spec's seed).
A spec of more than `max_runs` samples (DEFAULT_MAX_RUNS) is refused with
its count before any sample is made. Each sample is one `closed_loop.run`
into OUT/<name>/ with its metrics.json (cdpr_drake.simulation.metrics):

    OUT/summary.csv, OUT/summary.json   one row per sample: name, status,
                                        failure, parameters, metrics;
                                        rewritten (atomically) as each
                                        sample starts and ends
    OUT/results/<name>.json             a finished sample's row
    OUT/sweep.json                      the sweep's status, the driver's and
                                        workers' pids, counts by status
    OUT/spec.yaml                       the spec as loaded
    OUT/workers.log                     what the workers print
    OUT/figures/                        analysis.sweep_plots

A sample's status is "pending" (not started), "running", "ok" or "failed"
(the run's own outcome; a run that raises, or that takes longer than its
wall-time limit, is failed with the reason), "killed" (its worker process
died under it) or "interrupted" (the sweep was stopped while it ran). ok
and failed are finished; a rerun into the same OUT resumes: it runs only
the samples without a finished result of the same scenario (results/,
checked by the scenario's hash), so that an interrupted or killed sweep,
resumed, ends with the table of an uninterrupted one. Everything random
comes from the spec.

The samples run in worker processes, one sample at a time each: local
ones that this process starts (`workers`, the cores by default), or the
workers of an existing dask.distributed cluster (`scheduler`), where each
sample runs in a child process of its task. Either way a sample that goes
past its wall-time limit (`sample_wall_limit_s`, by default
DEFAULT_WALL_LIMIT_S plus WALL_LIMIT_PER_SIM_S per simulated second) is
killed, and a sample that fails, hangs or is killed does not stop the
others. No worker outlives the sweep: SIGINT or SIGTERM stops them and
writes the table; if this process is killed (SIGKILL), each worker, which
the kernel signals when its parent dies (Linux) and which also watches its
parent's pid, exits within a second.

The pseudo-key `model_error_scale` multiplies the spread of every model
error of the base scenario (Gaussian stddev, Uniform half-width about its
centre), for "failure rate against model-error size".
"""

import contextlib
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import re
import selectors
import signal
import subprocess
import sys
import threading
import time
import traceback
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.schema import (
    Deterministic,
    Gaussian,
    ToDistribution,
    Uniform,
    UniformDiscrete,
)
from pydrake.common.yaml import yaml_dump_typed

from cdpr_drake.common.config import load_yaml_file
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.limits import plain_name
from cdpr_drake.model.scenario import Distribution

# A grid value: written into the scenario as YAML (a string may be a whole
# YAML value, e.g. "!Gaussian {mean: 0, stddev: 0.004}").
Value = float | int | bool | str


MODEL_ERROR_SCALE = "model_error_scale"

# A spec of more samples is refused unless max_runs is raised: each sample
# is a run directory of a few MB and seconds to minutes of a core, so 1000
# E4 samples are about an hour on 4 cores and a few GB; a million (a typo
# in a Monte-Carlo count) would take weeks and fill the disk.
DEFAULT_MAX_RUNS = 1000

# A sample's wall-time limit by default: this, plus WALL_LIMIT_PER_SIM_S per
# simulated second (settle_s + duration_s), ten times slower than real time,
# where E4 runs at about 20 times faster.
DEFAULT_WALL_LIMIT_S = 120.0
WALL_LIMIT_PER_SIM_S = 10.0

# Each local worker is a process that has imported Drake (a few hundred MB).
MAX_WORKERS_PER_CORE = 4


@dataclasses.dataclass
class GridAxis:
    """One axis of the grid: a dotted scenario key and its values."""

    key: str = ""
    values: list[Value] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class RandomParameter:
    """A scenario key drawn from a distribution in every Monte-Carlo sample."""

    key: str = ""
    distribution: Distribution = 0.0


@dataclasses.dataclass
class MonteCarlo:
    samples: int = 1
    seed: int = 0
    # Each sample draws its own scenario seed (model errors, sensor noise).
    vary_seed: bool = True
    parameters: list[RandomParameter] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class SweepSpec:
    name: str = "sweep"
    description: str = ""
    # A built-in scenario or a YAML file (relative to the spec's folder).
    scenario: str = "E4"
    # key=value on every sample, as `cdpr-drake run --set`.
    overrides: list[str] = dataclasses.field(default_factory=list)
    grid: list[GridAxis] = dataclasses.field(default_factory=list)
    monte_carlo: MonteCarlo | None = None


@dataclasses.dataclass
class Sample:
    name: str
    scenario: str  # the base scenario
    params: dict
    overrides: list[str]
    duration_s: float = 0.0
    settle_s: float = 0.0
    # sha256 of the validated scenario (Scenario.to_dict): what a resumed
    # sweep checks a finished result against.
    scenario_sha256: str = ""


def scenario_sha256(scenario) -> str:
    """A scenario's hash: sha256 of its meta.json form, keys sorted."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def packaged_specs() -> list[str]:
    """The names of the sweep specs that ship with the package
    (analysis/sweeps/NAME.yaml)."""
    folder = resources.files("analysis") / "sweeps"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def spec_path(name_or_path) -> Path:
    """The file of a sweep spec: a path (a .yaml file, or any that exists)
    as it is, else the packaged spec of that name (`e4_kc_slack`)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists() or len(path.parts) > 1:
        return path
    packaged = resources.files("analysis") / "sweeps" / f"{path.name}.yaml"
    if not packaged.is_file():
        raise ConfigError(
            f"spec: expected a sweep spec file or one of {packaged_specs()}, "
            f"got {os.fspath(name_or_path)!r}"
        )
    return Path(str(packaged))


def load_spec(path) -> SweepSpec:
    """A sweep spec from a YAML file or a packaged spec's name (spec_path);
    bad input raises a one-line ConfigError that names the field."""
    path = spec_path(path)
    spec = load_yaml_file(SweepSpec, path, "sweep")
    plain_name(spec.name, "sweep.name")  # runs/sweeps/NAME by default
    base = Path(spec.scenario)
    if base.suffix in (".yaml", ".yml") and not base.is_absolute():
        spec.scenario = str(path.parent / base)
    return spec


def _yaml_value(value) -> str:
    """A grid or random value as YAML text for a `key=value` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str) and re.fullmatch(r"[-+]?[0-9.]+[eE][-+]?[0-9]+", value):
        value = float(value)  # 1e-4 in the spec: a number, not YAML 1.1's string
    if isinstance(value, float):
        text = repr(value)
        # PyYAML reads 1e-05 as a string: YAML 1.1 floats need a dot.
        if "e" in text and "." not in text:
            text = text.replace("e", ".0e")
        return text
    return str(value)


def _scaled(distribution, scale: float):
    """A model-error distribution with its spread times `scale`."""
    d = distribution
    if isinstance(d, Gaussian):
        return Gaussian(mean=d.mean, stddev=d.stddev * scale)
    if isinstance(d, Uniform):
        mid, half = (d.min + d.max) / 2, (d.max - d.min) / 2
        return Uniform(min=mid - half * scale, max=mid + half * scale)
    if isinstance(d, UniformDiscrete):
        mid = float(np.mean(d.values))
        return UniformDiscrete(values=[mid + (v - mid) * scale for v in d.values])
    return d  # a number or Deterministic: no spread


def _model_error_overrides(base, scale) -> list[str]:
    if isinstance(scale, bool) or not isinstance(scale, int | float) or scale < 0:
        raise ConfigError(f"expected a number ≥ 0, got {scale!r}")
    out = []
    for f in dataclasses.fields(base.model_errors):
        d = _scaled(getattr(base.model_errors, f.name), float(scale))
        if isinstance(d, Gaussian | Uniform | UniformDiscrete | Deterministic):
            tag = type(d).__name__
            body = yaml_dump_typed(d).strip().replace("\n", ", ")
            out.append(f"model_errors.{f.name}=!{tag} {{{body}}}")
        else:
            out.append(f"model_errors.{f.name}={_yaml_value(float(d))}")
    return out


def _overrides(base, key: str, value) -> list[str]:
    if key == MODEL_ERROR_SCALE:
        return _model_error_overrides(base, value)
    return [f"{key}={_yaml_value(value)}"]


def _check_key(key: str, where: str) -> None:
    if key == MODEL_ERROR_SCALE:
        return
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"{where}: expected a dotted scenario key, got {key!r}")


def sample_count(spec: SweepSpec) -> int:
    """How many samples the spec makes: the grid's points times the
    Monte-Carlo samples (not checked here: make_samples checks them)."""
    mc = spec.monte_carlo or MonteCarlo(samples=1, vary_seed=False)
    count = mc.samples if isinstance(mc.samples, int) else 1
    for axis in spec.grid:
        count *= len(axis.values)
    return count


def check_size(spec: SweepSpec, max_runs: int = DEFAULT_MAX_RUNS) -> int:
    """The spec's sample count, refused above max_runs (one line with the
    count) before a sample is made."""
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 1:
        raise ConfigError(f"--max-runs: expected a whole number ≥ 1, got {max_runs!r}")
    count = sample_count(spec)
    if count > max_runs:
        sizes = [str(len(a.values)) for a in spec.grid]
        if spec.monte_carlo is not None:
            sizes.append(f"{spec.monte_carlo.samples} Monte-Carlo")
        raise ConfigError(
            f"sweep: {count} samples ({' × '.join(sizes)}), more than --max-runs "
            f"{max_runs}; expected at most {max_runs} (raise --max-runs to run "
            f"more)"
        )
    return count


def make_samples(spec: SweepSpec, max_runs: int = DEFAULT_MAX_RUNS) -> list[Sample]:
    """Every sample of the sweep, each checked as a scenario. A bad spec
    raises ConfigError naming the field (`grid[1].values[2]: ...`), and a
    spec of more than max_runs samples is refused first (check_size)."""
    from cdpr_drake.model.scenario import load_scenario

    check_size(spec, max_runs)

    def scenario(overrides, where):
        try:
            return load_scenario(spec.scenario, overrides)
        except ConfigError as e:
            # "scenario: cannot read ..." needs no second "scenario: ".
            if str(e).startswith(f"{where}: "):
                raise
            raise ConfigError(f"{where}: {e}") from None

    common = ["record=false", *spec.overrides]
    base = scenario(common, "scenario" if not spec.overrides else "overrides")
    keys = [axis.key for axis in spec.grid]
    for i, axis in enumerate(spec.grid):
        _check_key(axis.key, f"grid[{i}].key")
        if not axis.values:
            raise ConfigError(f"grid[{i}].values: expected at least one value")
        if axis.key in keys[:i]:
            raise ConfigError(f"grid[{i}].key: {axis.key!r} is already an axis")
        for j, v in enumerate(axis.values):
            where = f"grid[{i}].values[{j}]"
            try:
                extra = _overrides(base, axis.key, v)
            except ConfigError as e:
                raise ConfigError(f"{where}: {e}") from None
            scenario(common + extra, where)
    mc = spec.monte_carlo or MonteCarlo(samples=1, vary_seed=False)
    if isinstance(mc.samples, bool) or mc.samples < 1:
        raise ConfigError(
            f"monte_carlo.samples: expected a whole number ≥ 1, got {mc.samples}"
        )
    if not 0 <= mc.seed < 2**32:
        raise ConfigError(f"monte_carlo.seed: expected 0 to 2**32 - 1, got {mc.seed}")
    for i, p in enumerate(mc.parameters):
        _check_key(p.key, f"monte_carlo.parameters[{i}].key")
        if p.key in keys:
            raise ConfigError(
                f"monte_carlo.parameters[{i}].key: {p.key!r} is also a grid axis"
            )
    generator = RandomGenerator(mc.seed)
    draws = []
    for _ in range(mc.samples):
        draw = {}
        if mc.vary_seed:
            draw["seed"] = int(generator()) % 2**32
        for p in mc.parameters:
            draw[p.key] = float(ToDistribution(p.distribution).Sample(generator))
        draws.append(draw)
    samples = []
    grid = itertools.product(*(axis.values for axis in spec.grid))
    for point, draw in itertools.product(list(grid), draws):
        params = dict(zip(keys, point, strict=True)) | draw
        overrides = list(common)
        for key, value in params.items():
            overrides += _overrides(base, key, value)
        name = f"{len(samples):04d}"
        s = scenario(overrides, f"sample {name} {params}")
        samples.append(
            Sample(
                name,
                spec.scenario,
                params,
                overrides,
                s.duration_s,
                s.settle_s,
                scenario_sha256(s),
            )
        )
    return samples


def _summary_metrics(metrics: dict) -> dict:
    """metrics.json flattened for one table row."""
    out = {}
    recovery = metrics.get("slack_recovery_time_s", {})
    times = list(recovery.values())
    out["recovery_time_s"] = None if None in times or not times else max(times)
    for cable, t in recovery.items():
        out[f"recovery_{cable}_s"] = t
    for k, v in metrics.items():
        if k == "unstable_intervals":
            out["unstable_time_s"] = float(sum(b - a for a, b in v))
        elif k != "slack_recovery_time_s":
            out[k] = v
    return out


def _done(run_dir: Path, scenario) -> dict | None:
    """The meta.json of a finished run of this scenario in run_dir, if any."""
    import json

    try:
        meta = json.loads((run_dir / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    finished = meta.get("status") in ("ok", "failed")
    has_signals = (run_dir / "signals.npz").exists()
    if finished and has_signals and meta.get("scenario") == scenario.to_dict():
        return meta
    return None


def run_sample(sample: Sample, out: str) -> dict:
    """Runs one sample into out/<name>; returns its summary row. Never
    raises: a failure is the row's status and reason."""
    from cdpr_drake.common.files import write_json
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import run
    from cdpr_drake.simulation.metrics import compute_metrics

    run_dir = Path(out) / sample.name
    row = {"name": sample.name, "status": "failed", "failure": None, "skipped": False}
    start = time.perf_counter()
    try:
        scenario = load_scenario(sample.scenario, sample.overrides)
        row["seed"] = scenario.seed
        meta = _done(run_dir, scenario)
        if meta is not None:
            row["skipped"] = True
        else:
            meta = run(scenario, run_dir, meshcat=None).meta
        row.update(
            status=meta["status"],
            failure=meta.get("failure"),
            sim_time_s=meta.get("sim_time_s"),
            wall_time_s=meta.get("wall_time_s"),
        )
        metrics = compute_metrics(run_dir)
        write_json(run_dir / "metrics.json", metrics)
        row.update(_summary_metrics(metrics))
    except Exception as e:  # recorded, never raised: the sweep goes on
        row["failure"] = row["failure"] or (
            " ".join(str(e).split()) or type(e).__name__
        )
        row["error"] = traceback.format_exc()
    row.setdefault("wall_time_s", time.perf_counter() - start)
    return row


COLUMNS = ("name", "status", "failure", "skipped", "seed")

# The finished statuses: a resumed sweep keeps these results.
FINISHED = ("ok", "failed")

RESULTS_DIR = "results"


def wall_limit(sample: Sample, limit_s: float | None = None) -> float:
    """A sample's wall-time limit: limit_s if given, else
    DEFAULT_WALL_LIMIT_S + WALL_LIMIT_PER_SIM_S × its simulated time."""
    if limit_s is not None:
        return float(limit_s)
    return DEFAULT_WALL_LIMIT_S + WALL_LIMIT_PER_SIM_S * (
        sample.settle_s + sample.duration_s
    )


def _pending_row(sample: Sample, status: str = "pending", failure=None) -> dict:
    return {
        "name": sample.name,
        "status": status,
        "failure": failure,
        "skipped": False,
    }


def finished_result(out: Path, sample: Sample) -> dict | None:
    """The row of results/<name>.json if it is a finished result of this
    sample's scenario, else None."""
    try:
        row = json.loads((out / RESULTS_DIR / f"{sample.name}.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or row.get("status") not in FINISHED:
        return None
    if row.get("scenario_sha256") != sample.scenario_sha256:
        return None
    return row


def _row_text(row: dict) -> str:
    """A row as one JSON line (NaN kept, numpy values as Python's): the form
    a worker sends and results/ keeps, so that a resumed row reads back as a
    fresh one."""

    def plain(value):
        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
        return str(value)

    return json.dumps(row, default=plain)


# --- the worker processes ------------------------------------------------------

# The environment variable that gives a worker its driver's pid.
DRIVER_PID_ENV = "CDPR_DRAKE_SWEEP_DRIVER"

# How often a worker checks that its driver is alive (s).
PARENT_CHECK_S = 0.5


def _exit_with_parent(parent: int) -> None:
    """Makes this process exit when `parent` does: the kernel's parent-death
    signal (Linux), and a thread that watches the parent's pid (anywhere)."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass  # not Linux: the thread below
    if os.getppid() != parent:
        os._exit(3)  # the parent died before the signal was set

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(3)

    threading.Thread(target=watch, daemon=True).start()


# A worker's first line: it has imported what a sample needs.
READY = {"ready": True}


def worker_main() -> None:
    """A sweep worker: imports what a run needs, says READY, then reads one
    job a line on stdin ({"sample": ..., "out": ...}), runs it (run_sample)
    and writes its row as one line on the stdout it started with; what
    anything else prints goes to stderr."""
    _exit_with_parent(int(os.environ.get(DRIVER_PID_ENV, os.getppid())))
    # Ctrl-C on a terminal is the driver's to handle; SIGTERM stops a run
    # as an interrupt (harness), keeping what it has simulated.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    channel = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    import cdpr_drake.simulation.closed_loop  # noqa: F401  before the clock starts
    import cdpr_drake.simulation.metrics  # noqa: F401

    channel.write(json.dumps(READY) + "\n")
    channel.flush()
    for line in sys.stdin:
        job = json.loads(line)
        row = run_sample(Sample(**job["sample"]), job["out"])
        channel.write(_row_text(row) + "\n")
        channel.flush()


def _worker_command() -> list[str]:
    return [
        sys.executable,
        "-c",
        "from analysis.sweep import worker_main; worker_main()",
    ]


def _worker_env() -> dict:
    """The environment of a worker: this one, with the folder of `analysis`
    on PYTHONPATH and the driver's pid."""
    root = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    return {
        **os.environ,
        "PYTHONPATH": root + (os.pathsep + path if path else ""),
        DRIVER_PID_ENV: str(os.getpid()),
    }


class _Worker:
    """One local worker process, in a process group of its own (so that it
    and anything it starts are killed together, and a terminal's Ctrl-C
    reaches the driver only)."""

    def __init__(self, log):
        self.process = subprocess.Popen(
            _worker_command(),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            env=_worker_env(),
            start_new_session=True,
            text=True,
        )
        self.ready = False  # it has said READY
        self.sample: Sample | None = None
        self.started = 0.0
        self.limit = math.inf

    @property
    def pid(self) -> int:
        return self.process.pid

    def read_ready(self) -> bool:
        """Reads its first line: True if READY, False if the process died."""
        line = self.process.stdout.readline()
        with contextlib.suppress(ValueError):
            self.ready = json.loads(line) == READY
        return self.ready

    def start(self, sample: Sample, out: Path, limit: float) -> None:
        job = {"sample": dataclasses.asdict(sample), "out": str(out)}
        self.process.stdin.write(json.dumps(job) + "\n")
        self.process.stdin.flush()
        self.sample, self.started, self.limit = sample, time.monotonic(), limit

    def read_row(self) -> dict | None:
        """The row of the sample it ran, or None if the process died."""
        line = self.process.stdout.readline()
        try:
            row = json.loads(line) if line.endswith("\n") else None
        except ValueError:
            row = None
        self.sample = None
        return row if isinstance(row, dict) else None

    def exit_reason(self) -> str:
        """Why the process ended, once it has."""
        try:
            code = self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.kill()
            code = self.process.returncode
        if code is not None and code < 0:
            return f"its worker process was killed by {signal.Signals(-code).name}"
        return f"its worker process exited with status {code}"

    def kill(self, sig=signal.SIGKILL) -> None:
        try:
            os.killpg(self.process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
        if sig == signal.SIGKILL:
            self.process.wait()

    def close(self, grace_s: float = 2.0) -> None:
        """Stops the process: end of input, then SIGTERM, then SIGKILL."""
        if self.process.poll() is None:
            with contextlib.suppress(OSError):
                self.process.stdin.close()
            if self.sample is not None:
                self.kill(signal.SIGTERM)
            try:
                self.process.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                pass
        self.kill()  # the process group, whatever is left of it
        for stream in (self.process.stdin, self.process.stdout):
            with contextlib.suppress(OSError):
                stream.close()


def run_sample_in_child(sample: Sample, out: str, limit_s: float) -> dict:
    """run_sample in a worker process of its own, killed after limit_s of
    wall time: how a dask task runs a sample."""
    with open(Path(out) / "workers.log", "a") as log:
        worker = _Worker(log)
        try:
            if not worker.read_ready():
                return _pending_row(sample, "killed", worker.exit_reason())
            worker.start(sample, Path(out), limit_s)
            ready = selectors.DefaultSelector()
            ready.register(worker.process.stdout, selectors.EVENT_READ)
            if not ready.select(timeout=limit_s):
                return _timed_out(sample, limit_s)
            row = worker.read_row()
            if row is None:
                return _pending_row(sample, "killed", worker.exit_reason())
            return row
        finally:
            worker.close()


def _timed_out(sample: Sample, limit_s: float) -> dict:
    row = _pending_row(
        sample,
        "failed",
        f"killed after {limit_s:g} s of wall time, the sample's limit "
        f"(--sample-wall-limit)",
    )
    return row


# --- the driver -----------------------------------------------------------------


class _Table:
    """The rows of every sample, written as summary.json and summary.csv
    (atomically) at each change, and sweep.json with the sweep's status."""

    def __init__(self, spec: SweepSpec, samples: list, out: Path):
        self.spec, self.samples, self.out = spec, samples, out
        self.rows = {s.name: _pending_row(s) for s in samples}
        self.status = "running"
        # The pids of the live workers, and of the one running each sample.
        self.worker_pids: list[int] = []
        self.running: dict[str, int] = {}
        self.start = time.perf_counter()
        # The sample phase (s from the start): the first sample started, the
        # last finished; its rate is what more workers buy.
        self.first_started = self.last_finished = None

    def set(self, sample: Sample, row: dict) -> None:
        now = time.perf_counter() - self.start
        if row.get("status") == "running" and self.first_started is None:
            self.first_started = now
        elif row.get("status") in FINISHED:
            self.last_finished = now
        self.rows[sample.name] = row
        self.write()

    def table(self) -> list:
        out = []
        for s in self.samples:
            row = dict(self.rows[s.name])
            row.pop("scenario_sha256", None)
            out.append({**row, **{f"param:{k}": v for k, v in s.params.items()}})
        return out

    def write(self) -> None:
        from cdpr_drake.common.files import write_json

        table = self.table()
        write_summary(self.out, table)
        counts = {}
        for row in table:
            counts[row["status"]] = counts.get(row["status"], 0) + 1
        write_json(
            self.out / "sweep.json",
            {
                "name": self.spec.name,
                "status": self.status,
                "samples": len(self.samples),
                "counts": counts,
                "pid": os.getpid(),
                "worker_pids": self.worker_pids,
                "running": self.running,
                "wall_time_s": time.perf_counter() - self.start,
                "first_sample_started_s": self.first_started,
                "last_sample_finished_s": self.last_finished,
            },
        )


def _finish_row(table: _Table, sample: Sample, row: dict) -> None:
    """Records a sample's row; a finished one also in results/."""
    from cdpr_drake.common.files import atomic_write

    row = {**row, "scenario_sha256": sample.scenario_sha256}
    if row.get("status") in FINISHED:
        text = _row_text(row) + "\n"
        atomic_write(
            table.out / RESULTS_DIR / f"{sample.name}.json",
            lambda f: f.write(text.encode()),
        )
        row = json.loads(text)  # as a resumed sweep reads it back
    table.set(sample, row)


# A worker that dies before it is ready this many times in a row ends the
# sweep (it cannot start: workers.log says why).
MAX_START_FAILURES = 3


def _run_local(table: _Table, todo: list, workers: int, limit_s, bar) -> None:
    """Runs `todo` on `workers` local worker processes, recording each row as
    it ends; on an interrupt, the running samples are "interrupted"."""
    out = table.out
    queue = list(todo)
    pool: list[_Worker] = []
    ready = selectors.DefaultSelector()
    done = 0.0
    start_failures = 0

    def end(s: Sample, row: dict) -> None:
        _finish_row(table, s, row)
        table.running.pop(s.name, None)
        bar.update(done)

    with open(out / "workers.log", "a") as log:

        def drop(w: _Worker) -> None:
            ready.unregister(w.process.stdout)
            w.close()
            pool.remove(w)
            table.worker_pids.remove(w.pid)

        try:
            while queue or any(w.sample is not None for w in pool):
                busy = sum(w.sample is not None for w in pool)
                while len(pool) < min(workers, busy + len(queue)):
                    w = _Worker(log)
                    pool.append(w)
                    table.worker_pids.append(w.pid)
                    ready.register(w.process.stdout, selectors.EVENT_READ, w)
                for w in pool:
                    if not (w.ready and w.sample is None and queue):
                        continue
                    s = queue.pop(0)
                    try:
                        w.start(s, out, wall_limit(s, limit_s))
                    except OSError:  # it died idle: the sample waits for another
                        queue.insert(0, s)
                        continue
                    table.running[s.name] = w.pid
                    table.set(s, _pending_row(s, "running"))
                for key, _ in ready.select(timeout=0.2):
                    w = key.data
                    if not w.ready:
                        if w.read_ready():
                            start_failures = 0
                            continue
                        drop(w)
                        start_failures += 1
                        if start_failures >= MAX_START_FAILURES:
                            raise ConfigError(
                                f"sweep: a worker process cannot start "
                                f"({w.exit_reason()}); see {out / 'workers.log'}"
                            )
                        continue
                    s = w.sample
                    row = w.read_row()
                    if s is None:
                        if row is None:
                            drop(w)  # it died idle
                        continue
                    done += s.settle_s + s.duration_s
                    if row is None:  # the worker died under the sample
                        row = _pending_row(s, "killed", w.exit_reason())
                        drop(w)
                    end(s, row)
                now = time.monotonic()
                for w in list(pool):
                    s = w.sample
                    if s is not None and now - w.started > w.limit:
                        w.kill()
                        done += s.settle_s + s.duration_s
                        drop(w)
                        end(s, _timed_out(s, w.limit))
        except KeyboardInterrupt:
            # By the table, not the pool: the interrupt may land between a
            # worker handing its row back and the row being recorded.
            for s in todo:
                if table.rows[s.name]["status"] == "running":
                    table.rows[s.name] = _pending_row(
                        s, "interrupted", "the sweep was interrupted"
                    )
            raise
        finally:
            for w in pool:
                w.close()
            table.worker_pids.clear()
            table.running.clear()


def _client(scheduler):
    """A dask.distributed Client of the cluster at `scheduler`."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError(
            "sweep: --scheduler needs dask.distributed "
            '(pip install "cdpr_drake[sweep]")'
        ) from None
    return Client(scheduler)


def _run_dask(table: _Table, todo: list, scheduler: str, limit_s, bar) -> None:
    """Runs `todo` on the dask cluster at `scheduler`, each sample in a child
    process of its task (run_sample_in_child), recording each row as it
    ends."""
    from dask.distributed import as_completed

    client = _client(scheduler)
    try:
        futures = {}
        for s in todo:
            future = client.submit(
                run_sample_in_child,
                s,
                str(table.out),
                wall_limit(s, limit_s),
                key=f"{table.spec.name}-{s.name}",
                pure=False,
            )
            futures[future] = s
            table.set(s, _pending_row(s, "running"))
        done = 0.0
        for future in as_completed(futures):
            s = futures[future]
            try:
                row = future.result()
            except Exception as e:  # the task itself was lost (worker deaths)
                row = _pending_row(
                    s, "killed", f"lost by dask: {' '.join(str(e).split())}"
                )
            _finish_row(table, s, row)
            done += s.settle_s + s.duration_s
            bar.update(done)
    except KeyboardInterrupt:
        for s in futures.values():
            if table.rows[s.name]["status"] == "running":
                table.rows[s.name] = _pending_row(
                    s, "interrupted", "the sweep was interrupted"
                )
        raise
    finally:
        client.close()


def sweep(
    spec: SweepSpec,
    out,
    workers=None,
    scheduler=None,
    plots=True,
    max_runs: int = DEFAULT_MAX_RUNS,
    sample_wall_limit_s: float | None = None,
) -> list:
    """Runs every sample of `spec` that has no finished result in `out` yet,
    on `workers` local worker processes (default: the cores) or the dask
    cluster at `scheduler`, and writes the table as they end (module
    docstring). Returns the rows, in sample order. An interrupt
    (KeyboardInterrupt, or SIGTERM on the main thread) stops the workers,
    writes the table with each sample's status and is raised again."""
    from cdpr_drake.simulation.harness import Progress, sigterm_interrupts

    cores = os.cpu_count() or 1
    if workers is not None and (
        isinstance(workers, bool)
        or not isinstance(workers, int)
        or not 1 <= workers <= MAX_WORKERS_PER_CORE * cores
    ):
        raise ConfigError(
            f"--workers: expected a whole number 1 to {MAX_WORKERS_PER_CORE * cores} "
            f"({MAX_WORKERS_PER_CORE} a core: each worker is a process that has "
            f"imported Drake), got {workers!r}"
        )
    if sample_wall_limit_s is not None and not (
        isinstance(sample_wall_limit_s, int | float)
        and not isinstance(sample_wall_limit_s, bool)
        and 0 < sample_wall_limit_s < math.inf
    ):
        raise ConfigError(
            f"--sample-wall-limit: expected a positive number of seconds, got "
            f"{sample_wall_limit_s!r}"
        )
    samples = make_samples(spec, max_runs)
    out = Path(out)
    try:
        (out / RESULTS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"--out {out}: cannot be made ({e.strerror})") from None
    (out / "spec.yaml").write_text(yaml_dump_typed(spec))
    table = _Table(spec, samples, out)
    todo = []
    for s in samples:
        row = finished_result(out, s)
        if row is None:
            todo.append(s)
        else:
            table.rows[s.name] = {**row, "skipped": True}
    table.write()
    bar = Progress(sum(s.settle_s + s.duration_s for s in todo), f"{len(todo)} samples")
    try:
        with sigterm_interrupts():
            if todo and scheduler:
                _run_dask(table, todo, scheduler, sample_wall_limit_s, bar)
            elif todo:
                n = min(workers or cores, len(todo))
                _run_local(table, todo, n, sample_wall_limit_s, bar)
    except BaseException as e:
        table.status = "interrupted" if isinstance(e, KeyboardInterrupt) else "failed"
        table.write()
        raise
    finally:
        bar.close()
    table.status = "done"
    table.write()
    rows = table.table()
    if plots:
        from analysis.sweep_plots import plot_sweep

        plot_sweep(rows, out / "figures")
    return rows


def write_summary(out: Path, table: list) -> None:
    """summary.json and summary.csv of the rows, each written atomically."""
    from cdpr_drake.common.files import atomic_write, write_json

    write_json(out / "summary.json", {"samples": table})
    columns = list(COLUMNS)
    for row in table:
        columns += [k for k in row if k not in columns and k != "error"]
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, columns, extrasaction="ignore")
    w.writeheader()
    for row in table:
        w.writerow({k: _cell(row.get(k)) for k in columns})
    atomic_write(out / "summary.csv", lambda f: f.write(text.getvalue().encode()))


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
