"""Simulating Fig. 4 from a scenario to an outcome, and the run directory it
writes, through the run harness."""

from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from cdpr_drake.assembly.closed_loop import Handles, make_diagram, settled_state
from cdpr_drake.model.features import corner_features
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.scenario import Models, Scenario, make_models
from cdpr_drake.model.stability import stability_batch
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.simulation.harness import (
    FailureChecks,
    RunEnding,
    RunSetup,
    run_to_directory,
    simulate_to_outcome,
    without_pacing,
)
from cdpr_drake.simulation.run_dir import RunDirectory
from cdpr_drake.simulation.signals import LoggedSignals, read_loggers


class _Ending(RunEnding):
    """The monitor of an E-type run: converged, or failed (FailureChecks).
    Checks once per control period."""

    def __init__(self, scenario: Scenario, handles: Handles, diagram):
        super().__init__(diagram, scenario.control_period)
        self.scenario = scenario
        self.h = handles
        self.checks = FailureChecks(
            scenario.end.max_speed_m_per_s,
            handles.models.true_robot.max_tension,
            scenario.end.target_lost_timeout_s,
        )
        self.converged_since = None
        self.converged_at = None
        self.stopped_converged = False

    def check(self, root_context, t):
        h, end = self.h, self.scenario.end
        plant_context = h.plant.GetMyContextFromRoot(root_context)
        x = plant_context.get_continuous_state_vector().CopyToVector()
        tau = h.plant.tension_output.Eval(plant_context)
        fe_context = h.feature_extraction.GetMyContextFromRoot(root_context)
        visible = h.feature_extraction.visible_output.Eval(fe_context)[0] > 0.5
        failure = self.checks.check(t, x, tau, visible)
        if failure:
            return self.fail(failure)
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
                    return self.done("converged")
        else:
            self.converged_since = None
            self.converged_at = None
        return EventStatus.DidNothing()

    def fields(self, outcome) -> dict:
        return {
            "converged": self.converged_at is not None,
            "time_to_converge_s": self.converged_at,
        }


def stability_signals(models: Models, scenario: Scenario, signals: dict, **kw):
    """(min_eig (N,), n_taut (N,)) of Π at every logged sample:
    stability.stability_batch with the scenario's camera, τ_t and servo law
    (for IBVS the 6×6 L̂⁺ L A_d⁻¹ A⁺ Â Â_d)."""
    camera = scenario.camera
    if scenario.servo.law != "2.5d":
        kw.update(
            law=scenario.servo.law,
            p_TQ=tag_corners_T(camera.tag_size_m),
            ibvs_interaction=scenario.servo.ibvs_interaction,
        )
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


def derive_sample_signals(handles: Handles, signals: dict) -> None:
    """Adds to the logged signals of an E-type run (in place) the per-sample
    ones computed from them: the visibility as booleans, the depth as a
    vector, stability_min_eig and n_taut (eq. 10, as StabilityMonitor; the
    servo law's Π). Π is computed from the logs in one vectorised pass
    (stability.stability_batch), for each chunk as it is written and for the
    whole run at its end: it feeds nothing in the loop, and an online
    monitor would slow every control period."""
    signals["target_visible"] = signals["target_visible"][:, 0] > 0.5
    signals["depth"] = signals["depth"][:, 0]
    signals["stability_min_eig"], signals["n_taut"] = stability_signals(
        handles.models, handles.scenario, signals
    )


def constant_signals(handles: Handles) -> dict:
    """The signals of an E-type run that are one per run: features_desired
    (the 2½D s*, whatever the law) and, with IBVS, features_ibvs_desired
    (the corners' s*)."""
    constants = {"features_desired": np.asarray(handles.s_desired)}
    if "features_ibvs" in handles.loggers:
        fe = handles.feature_extraction
        constants["features_ibvs_desired"] = corner_features(fe.X_CdT, fe.p_TQ)[0]
    return constants


def derive_signals(handles: Handles, signals: dict) -> None:
    """Adds to the logged signals of an E-type run (in place) the ones
    computed from them: `derive_sample_signals`'s, then `constant_signals`'s."""
    derive_sample_signals(handles, signals)
    signals.update(constant_signals(handles))


def logged_signals(handles: Handles, root_context) -> dict:
    """The signals of signals.npz, from the loggers of an E-type diagram."""
    signals = read_loggers(handles.loggers, root_context)
    derive_signals(handles, signals)
    return signals


def setup_run(
    scenario: Scenario,
    meshcat=None,
    label=None,
    models=None,
    out_dir=None,
    signals_dir=None,
) -> tuple[RunSetup, Handles]:
    """Builds a scenario's diagram and its Simulator at the settled initial
    state, for the run harness; returns (RunSetup, Handles). With `out_dir`
    the rendered camera's video and, with a `meshcat` and scenario.record,
    recording.html are written there; with `signals_dir`, the signals are
    streamed there in chunks as the run goes (signals.LoggedSignals)."""
    diagram, h = make_diagram(scenario, models=models, meshcat=meshcat, out_dir=out_dir)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    x0 = settled_state(without_pacing(scenario), h.models.true_robot, h.initial_lengths)
    h.plant.GetMyMutableContextFromRoot(root).SetContinuousState(x0)
    ending = _Ending(scenario, h, diagram)
    on_exit = [ending.fields]
    if h.camera_video is not None:

        def finish_video(outcome):
            paths = h.camera_video.finish().items()
            return {"camera_video": {k: str(v) for k, v in paths}}

        on_exit.append(finish_video)
    if meshcat is not None and scenario.record:
        from cdpr_drake.systems.visualizer import start_recording, write_recording

        start_recording(meshcat)
        if out_dir is not None:
            path = Path(out_dir) / "recording.html"

            def finish_recording(outcome):
                write_recording(meshcat, path)

            on_exit.append(finish_recording)
    setup = RunSetup(
        simulator,
        scenario.duration_s,
        label or scenario.experiment,
        monitor=ending,
        sink=LoggedSignals(
            h.loggers,
            lambda signals: derive_sample_signals(h, signals),
            constant_signals(h),
            signals_dir,
        ),
        on_exit=on_exit,
    )
    return setup, h


def simulate(scenario: Scenario, meshcat=None, label=None, models=None, out_dir=None):
    """Builds and simulates a scenario; returns (signals, outcome dict, Handles).

    Every way out of the simulation loop keeps the signals logged so far:
    Ctrl-C (or SIGTERM inside `sigterm_interrupts`) gives status
    "interrupted", a monitor failure or an exception from a block gives
    "failed" with the reason (and the exception's traceback in
    outcome["error"]). The outcome's fields are harness.Outcome's plus
    "converged" and "time_to_converge_s".
    """
    setup, h = setup_run(scenario, meshcat, label, models, out_dir)
    outcome, signals = simulate_to_outcome(setup)
    return signals, outcome.to_dict(), h


def run(scenario: Scenario, out, meshcat=None) -> RunDirectory:
    """Simulates a scenario and writes its run directory.

    Bad input is refused (ConfigError) before the directory is made. Then
    meta.json says "running" until the run ends, and on every way out it is
    rewritten with the status ("ok", "failed", "interrupted") and the
    signals logged so far are written beside it (harness.run_to_directory).
    """
    scenario.validate()
    models = make_models(scenario)

    def prepare(run_dir: RunDirectory) -> RunSetup:
        run_dir.meta.update(
            **models.to_meta(),
            gravity=GRAVITY_W.tolist(),
            model_error_samples={
                k: np.asarray(v).tolist() for k, v in models.samples.items()
            },
        )
        run_dir.write_meta()
        setup, _ = setup_run(
            scenario,
            meshcat,
            models=models,
            out_dir=run_dir.path,
            signals_dir=run_dir.signals_dir,
        )
        return setup

    return run_to_directory(
        out, scenario.experiment, scenario.to_dict(), scenario.seed, prepare
    )
