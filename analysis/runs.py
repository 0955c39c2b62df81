"""Running a set of closed-loop experiments into one folder, several at a time:
what reproduce and the tension-management comparison share."""

import concurrent.futures
import multiprocessing
import os
import sys
from pathlib import Path

from analysis.figures import EXPERIMENTS
from cdpr_drake.simulation.harness import Progress


class _NotATerminal:
    """A worker's stderr as a pipe would be, so that Progress stays silent
    there: several workers' bars would overwrite each other's line."""

    def __init__(self, stream):
        self._stream = stream

    def isatty(self) -> bool:
        return False

    def __getattr__(self, name):
        return getattr(self._stream, name)


def quiet_worker() -> None:
    """A worker process's initializer: its progress bar stays silent."""
    sys.stderr = _NotATerminal(sys.stderr)


def run_experiment(name: str, out, overrides=()) -> dict:
    """Simulates one experiment into out/name; returns its meta.json. A
    scenario that records (record: true) leaves out/name/recording.html."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import run

    scenario = load_scenario(name, list(overrides))
    meshcat = None
    if scenario.record:
        from cdpr_drake.systems.visualizer import make_meshcat

        meshcat = make_meshcat()
    try:
        run_dir = run(scenario, Path(out) / name, meshcat=meshcat)
    except Exception as e:  # the run directory says so too
        return {"experiment": name, "status": "failed", "failure": str(e)}
    return run_dir.meta


def scenario_overrides(
    camera="geometric", duration=None, overrides=(), record=False
) -> list:
    """The `--set` overrides of a reproduce command line; record keeps each
    run's Meshcat replay (recording.html)."""
    extra = [f"camera.mode={camera}"] + ([] if record else ["record=false"])
    if duration is not None:
        extra.append(f"duration_s={duration}")
    return extra + list(overrides)


def run_all(out, experiments=EXPERIMENTS, overrides=(), jobs=None, extra=None) -> dict:
    """Runs the experiments, `jobs` at a time (default: one per core), with
    `overrides` plus `extra[name]` for each. Returns {name: meta}. With one
    job the runs share this process and each shows its own progress bar;
    with more, one bar follows the finished runs."""
    from cdpr_drake.model.scenario import load_scenario

    extra = extra or {}
    overrides_of = {n: list(overrides) + list(extra.get(n, ())) for n in experiments}
    # A bad override fails here, once, not in a worker.
    durations = {n: load_scenario(n, overrides_of[n]).duration_s for n in experiments}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(experiments)))
    metas = {}
    if jobs == 1:
        for name in experiments:
            metas[name] = run_experiment(name, out, overrides_of[name])
        return metas
    # The bar counts the simulated seconds of the finished runs.
    bar = Progress(sum(durations.values()), f"{len(experiments)} runs, {jobs} cores")
    bar.update(0.0)
    done = 0.0
    # spawn, not fork: a forked child would inherit Drake's and BLAS's threads.
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        jobs, mp_context=context, initializer=quiet_worker
    ) as pool:
        futures = {
            pool.submit(run_experiment, name, out, tuple(overrides_of[name])): name
            for name in experiments
        }
        for future in concurrent.futures.as_completed(futures):
            name = futures[future]
            metas[name] = future.result()
            done += durations[name]
            bar.update(done)
    bar.close()
    return {name: metas[name] for name in experiments}
