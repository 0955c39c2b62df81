"""Simulating Fig. 4 from a scenario to an outcome, and the run directory it
writes."""

import time
import traceback

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from cdpr_drake.assembly.closed_loop import Handles, make_diagram, settled_state
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.scenario import Models, Scenario, make_models
from cdpr_drake.model.stability import stability_batch
from cdpr_drake.simulation.harness import (
    FailureChecks,
    advance,
    interrupt_reason,
    interrupt_signal,
    signals_ignored,
    sigterm_interrupts,
)
from cdpr_drake.simulation.run_dir import RunDirectory


class _Ending:
    """The Simulator monitor that ends a run: converged, or failed. Checks
    once per control period (it is called after every integrator step)."""

    def __init__(self, scenario: Scenario, handles: Handles, diagram):
        self.scenario = scenario
        self.h = handles
        self.diagram = diagram
        self.next_check = 0.0
        self.checks = FailureChecks(
            scenario.end.max_speed_m_per_s,
            handles.models.true_robot.max_tension,
            scenario.end.target_lost_timeout_s,
        )
        self.converged_since = None
        self.converged_at = None
        self.failure = None
        self.stopped_converged = False

    def __call__(self, root_context):
        t = root_context.get_time()
        if t < self.next_check:
            return EventStatus.DidNothing()
        self.next_check = t + self.scenario.control_period
        h, end = self.h, self.scenario.end
        plant_context = h.plant.GetMyContextFromRoot(root_context)
        x = plant_context.get_continuous_state_vector().CopyToVector()
        tau = h.plant.tension_output.Eval(plant_context)
        fe_context = h.feature_extraction.GetMyContextFromRoot(root_context)
        visible = h.feature_extraction.visible_output.Eval(fe_context)[0] > 0.5
        failure = self.checks.check(t, x, tau, visible)
        if failure:
            return self._fail(failure)
        e = h.feature_extraction.features_output.Eval(fe_context) - h.s_desired
        if visible and np.linalg.norm(e) < end.converged_tolerance:
            if self.converged_since is None:
                self.converged_since = t
            if (
                self.converged_at is None
                and t - self.converged_since >= end.converged_hold_s
            ):
                self.converged_at = self.converged_since
                if end.stop_when_converged:
                    self.stopped_converged = True
                    return EventStatus.ReachedTermination(self.diagram, "converged")
        else:
            self.converged_since = None
            self.converged_at = None
        return EventStatus.DidNothing()

    def _fail(self, message):
        self.failure = message
        return EventStatus.Failed(self.diagram, message)


def stability_signals(models: Models, scenario: Scenario, signals: dict, **kw):
    """(min_eig (N,), n_taut (N,)) of Π at every logged sample:
    stability.stability_batch with the scenario's camera and τ_t."""
    camera = scenario.camera
    return stability_batch(
        models.true_robot,
        models.nominal_robot,
        models.true_X_PC,
        models.nominal_X_PC,
        camera.X_WT_transform(),
        camera.X_CdT_transform(),
        scenario.tca.tau_threshold_N,
        signals,
        **kw,
    )


def logged_signals(handles: Handles, root_context, s_desired) -> dict:
    """The signals of signals.npz from the loggers. stability_min_eig and
    n_taut (eq. 10, as StabilityMonitor) are computed here from the logged
    poses, features and readings, in one vectorised pass
    (stability.stability_batch). Speed: Π is computed after the run
    from the logs in one vectorised pass — it feeds nothing in the loop, and
    the online monitor cost ~13% of the E4 loop."""
    from cdpr_drake.simulation.plant_demo import state_signals

    logs = {k: v.FindLog(root_context) for k, v in handles.loggers.items()}
    state = logs.pop("state")
    signals = state_signals(state.sample_times(), state.data().T)
    n = len(signals["t"])
    for name, log in logs.items():
        signals[name] = log.data().T[:n]
    signals["target_visible"] = signals["target_visible"][:, 0] > 0.5
    signals["depth"] = signals["depth"][:, 0]
    signals["stability_min_eig"], signals["n_taut"] = stability_signals(
        handles.models, handles.scenario, signals
    )
    signals["features_desired"] = np.asarray(s_desired)
    return signals


def simulate(scenario: Scenario, meshcat=None, label=None, models=None, out_dir=None):
    """Builds and simulates a scenario; returns (signals, outcome dict, Handles).

    Every way out of the simulation loop keeps the signals logged so far:
    Ctrl-C (or SIGTERM inside `run`) gives status "interrupted", a monitor
    failure or an exception from a block gives "failed" with the reason (and
    the exception's type and traceback in outcome["error"]).
    """
    diagram, h = make_diagram(scenario, models=models, meshcat=meshcat, out_dir=out_dir)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    x0 = settled_state(scenario, h.models.true_robot, h.initial_lengths)
    h.plant.GetMyMutableContextFromRoot(root).SetContinuousState(x0)
    ending = _Ending(scenario, h, diagram)
    simulator.set_monitor(ending)
    status, failure, wall, extra = "ok", None, 0.0, {}
    if meshcat is not None and scenario.record:
        from cdpr_drake.systems.visualizer import start_recording

        start_recording(meshcat)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        wall = advance(simulator, scenario.duration_s, label or scenario.experiment)
    except KeyboardInterrupt as e:
        status, extra["signal"] = "interrupted", interrupt_signal(e)
        failure = interrupt_reason(extra["signal"])
    except Exception as e:  # a failed run keeps its logs, whatever failed
        status = "failed"
        failure = ending.failure or " ".join(str(e).split()) or type(e).__name__
        if ending.failure is None:
            extra["error"] = traceback.format_exc()
    wall = wall or (time.perf_counter() - start)
    with signals_ignored():
        signals = logged_signals(h, root, h.s_desired)
        if h.camera_video is not None:
            extra["camera_video"] = {
                k: str(v) for k, v in h.camera_video.finish().items()
            }
    outcome = {
        "status": status,
        "failure": failure,
        "sim_time_s": root.get_time(),
        "wall_time_s": wall,
        "real_time_factor": root.get_time() / wall if wall > 0 else None,
        "converged": ending.converged_at is not None,
        "time_to_converge_s": ending.converged_at,
        "num_derivative_evaluations": (
            simulator.get_integrator().get_num_derivative_evaluations()
        ),
        **extra,
    }
    return signals, outcome, h


def run(scenario: Scenario, out, meshcat=None) -> RunDirectory:
    """Simulates a scenario and writes its run directory.

    Bad input is refused (ConfigError) before the directory is made. Then
    meta.json says "running" until the run ends, and on every way out it is
    rewritten with the status ("ok", "failed", "interrupted") and the
    signals logged so far are written beside it. SIGTERM is handled as
    Ctrl-C while the run lasts (meta["signal"] says which); the final writes
    ignore both, so a second Ctrl-C cannot leave a run "running".
    """
    scenario.validate()
    models = make_models(scenario)
    run_dir = RunDirectory(out, scenario.experiment, scenario.to_dict(), scenario.seed)
    with sigterm_interrupts():
        _run_into(run_dir, scenario, models, meshcat)
    return run_dir


def _run_into(run_dir: RunDirectory, scenario: Scenario, models, meshcat) -> None:
    try:
        run_dir.meta.update(
            **models.to_meta(),
            gravity=GRAVITY_W.tolist(),
            model_error_samples={
                k: np.asarray(v).tolist() for k, v in models.samples.items()
            },
        )
        run_dir.write_meta()
        signals, outcome, _ = simulate(
            scenario, meshcat=meshcat, models=models, out_dir=run_dir.path
        )
    except BaseException as e:
        # Before or outside the simulation loop: nothing was logged yet.
        with signals_ignored():
            if isinstance(e, KeyboardInterrupt):
                run_dir.finish(
                    "interrupted",
                    " ".join(str(e).split()) or "interrupted before the simulation",
                    signal=interrupt_signal(e),
                )
            else:
                run_dir.finish(
                    "failed",
                    " ".join(str(e).split()) or type(e).__name__,
                    error=traceback.format_exc(),
                )
        raise
    with signals_ignored():
        run_dir.write_signals(signals)
        if meshcat is not None and scenario.record:
            from cdpr_drake.systems.visualizer import write_recording

            write_recording(meshcat, run_dir.path / "recording.html")
        status = outcome.pop("status")
        failure = outcome.pop("failure")
        run_dir.finish(status, failure, **outcome)
