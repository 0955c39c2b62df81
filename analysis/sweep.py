"""Parameter studies on dask.distributed: `cdpr-drake sweep SPEC.yaml`.

A sweep is data (hardware_sim style): a base scenario, overrides for every
sample, grid axes (dotted scenario keys with value lists, all combinations)
and an optional Monte-Carlo block (n samples per grid point, each with its
own scenario seed and random parameters, all drawn from the spec's seed).
Each sample is one `closed_loop.run` into OUT/<name>/ with its metrics.json
(cdpr_drake.simulation.metrics); the sweep then writes

    OUT/summary.csv, OUT/summary.json   one row per sample: name, status,
                                        failure, parameters, metrics
    OUT/spec.yaml                       the spec as loaded
    OUT/figures/                        analysis.sweep_plots

The samples run on a dask.distributed cluster: an embedded LocalCluster of
worker processes (one thread each: a run is single-threaded Python and
Drake) or, with `scheduler`, an existing one. A sample that fails (the run
fails, or raises) is a row with status "failed" and the reason; it never
stops the sweep. A worker that dies has its samples rerun elsewhere
(dask's own retry, distributed.scheduler.allowed-failures). Re-running a
sweep into the same OUT skips the samples whose run directory already holds
a finished run of the same scenario. Everything random comes from the spec,
so a sweep is reproducible.

The pseudo-key `model_error_scale` multiplies the spread of every model
error of the base scenario (Gaussian stddev, Uniform half-width about its
centre), for "failure rate against model-error size".
"""

import csv
import dataclasses
import itertools
import math
import os
import re
import time
import traceback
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
from cdpr_drake.model.scenario import Distribution

# A grid value: written into the scenario as YAML (a string may be a whole
# YAML value, e.g. "!Gaussian {mean: 0, stddev: 0.004}").
Value = float | int | bool | str


MODEL_ERROR_SCALE = "model_error_scale"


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


def load_spec(path) -> SweepSpec:
    """A sweep spec from YAML; bad input raises a one-line ConfigError that
    names the field."""
    path = Path(path)
    spec = load_yaml_file(SweepSpec, path, "sweep")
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


def make_samples(spec: SweepSpec) -> list[Sample]:
    """Every sample of the sweep, each checked as a scenario. A bad spec
    raises ConfigError naming the field (`grid[1].values[2]: ...`)."""
    from cdpr_drake.model.scenario import load_scenario

    def scenario(overrides, where):
        try:
            return load_scenario(spec.scenario, overrides)
        except ConfigError as e:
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
        samples.append(Sample(name, spec.scenario, params, overrides, s.duration_s))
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


def _client(workers, scheduler):
    """(client, cluster): the given scheduler's, or an embedded LocalCluster
    of `workers` processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            'sweep: needs dask.distributed (pip install "cdpr_drake[sweep]")'
        ) from None
    if scheduler:
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    # Processes, one thread each: Drake and the controller's Python hold
    # the GIL, so threads would not run samples in parallel.
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=40,
    )
    return Client(cluster), cluster


def sweep(spec: SweepSpec, out, workers=None, scheduler=None, plots=True) -> list:
    """Runs every sample of `spec` on dask and writes the summary (module
    docstring). Returns the rows, in sample order."""
    from cdpr_drake.common.files import write_json
    from cdpr_drake.simulation.harness import Progress

    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"--workers: expected a whole number ≥ 1, got {workers}")
    samples = make_samples(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.yaml").write_text(yaml_dump_typed(spec))
    client, cluster = _client(workers, scheduler)
    rows = {}
    start = time.perf_counter()
    try:
        from dask.distributed import as_completed

        futures = {
            client.submit(
                run_sample, s, str(out), key=f"{spec.name}-{s.name}", pure=False
            ): s
            for s in samples
        }
        bar = Progress(sum(s.duration_s for s in samples), f"{len(samples)} samples")
        done = 0.0
        for future in as_completed(futures):
            s = futures[future]
            try:
                rows[s.name] = future.result()
            except Exception as e:  # the task itself was lost (worker deaths)
                rows[s.name] = {
                    "name": s.name,
                    "status": "failed",
                    "failure": f"lost by dask: {' '.join(str(e).split())}",
                }
            done += s.duration_s
            bar.update(done)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - start
    table = []
    for s in samples:
        params = {f"param:{k}": v for k, v in s.params.items()}
        table.append({**rows[s.name], **params})
    write_summary(out, table)
    write_json(
        out / "sweep.json",
        {"name": spec.name, "samples": len(samples), "wall_time_s": wall},
    )
    if plots:
        from analysis.sweep_plots import plot_sweep

        plot_sweep(table, out / "figures")
    return table


def write_summary(out: Path, table: list) -> None:
    from cdpr_drake.common.files import write_json

    write_json(out / "summary.json", {"samples": table})
    columns = list(COLUMNS)
    for row in table:
        columns += [k for k in row if k not in columns and k != "error"]
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, columns, extrasaction="ignore")
        w.writeheader()
        for row in table:
            w.writerow({k: _cell(row.get(k)) for k in columns})


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
