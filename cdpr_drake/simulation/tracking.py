"""Tracking a mobile robot for hours (paper Sec. IV-D).

A mobile robot carries the servoed tag (id 0) round a closed track on the
floor at a constant speed that the controller does not know; the 2½D VS task
(eq. 2) keeps that tag at its desired pose X_CdT in the camera, so the
platform follows it. A second, fixed tag (id 1) of known pose X_WT2 lies on
the floor beside the track; whenever the camera sees it, the pose estimate is
replaced by

    X̂_WP = X_WT2 · X_CT2⁻¹ · X̂_PC⁻¹                   (known-tag correction)

with the measured X_CT2 and the nominal mount X̂_PC (PoseEstimator's
correction input). Laps are counted from the track phase of the robot.

The diagram reuses the blocks of Fig. 4 (closed_loop.py) and replaces the
camera by `TwoTagCamera`, whose servoed tag pose is an input. Geometric mode
only (both tags projected). The robot is holonomic: it keeps its heading, as
a platform that turned with a car-like robot would have to spin 360° a lap.

Signals go to disk in chunks (streamlog.py) at log_rate_hz (5 Hz by default),
per-lap statistics to DIR/laps.json as laps complete, and the outcome to
DIR/metrics.json and DIR/meta.json.
"""

import math
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from cdpr_drake.assembly.closed_loop import settled_state
from cdpr_drake.assembly.tracking import TrackingHandles, make_tracking_diagram
from cdpr_drake.common.files import write_json
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.scenario import make_models
from cdpr_drake.model.tracking import LapCounter, TrackingScenario
from cdpr_drake.simulation.harness import (
    FailureChecks,
    Outcome,
    RunEnding,
    RunSetup,
    run_to_directory,
    simulate_to_outcome,
    without_pacing,
)
from cdpr_drake.simulation.run_dir import RunDirectory
from cdpr_drake.simulation.signals import StreamedSignals


class _LapStatistics:
    """Running statistics of one lap, sampled at the control period."""

    def __init__(self, lap: int, t0: float, lengths, tensions):
        self.lap, self.t0 = lap, t0
        self.start_lengths = np.asarray(lengths).tolist()
        self.start_tensions = np.asarray(tensions).tolist()
        self.n = 0
        self.min_tension = math.inf
        self.max_tension = 0.0
        self.max_slack = 0
        self.slack_samples = 0
        self.est_pos, self.est_pos_max, self.est_ang_max = 0.0, 0.0, 0.0
        self.track_px, self.track_px_max, self.e_max = 0.0, 0.0, 0.0
        self.corrections = 0
        self.stab_checks, self.stab_lost, self.min_eig = 0, 0, math.inf

    def add(self, tau, n_slack, e_pos, e_ang, e_px, e_norm, corrected):
        self.n += 1
        self.min_tension = min(self.min_tension, float(tau.min()))
        self.max_tension = max(self.max_tension, float(tau.max()))
        self.max_slack = max(self.max_slack, n_slack)
        self.slack_samples += n_slack > 0
        self.est_pos += e_pos
        self.est_pos_max = max(self.est_pos_max, e_pos)
        self.est_ang_max = max(self.est_ang_max, e_ang)
        self.track_px += e_px
        self.track_px_max = max(self.track_px_max, e_px)
        self.e_max = max(self.e_max, e_norm)
        self.corrections += bool(corrected)

    def add_stability(self, min_eig):
        self.stab_checks += 1
        self.stab_lost += not min_eig > 0.0
        self.min_eig = min(self.min_eig, min_eig)

    def summary(self, t1: float, complete: bool) -> dict:
        n = max(self.n, 1)
        return {
            "lap": self.lap,
            "complete": complete,
            "t_start_s": self.t0,
            "t_end_s": t1,
            "min_tension_N": self.min_tension if self.n else None,
            "max_tension_N": self.max_tension if self.n else None,
            "max_slack_cables": self.max_slack,
            "slack_time_fraction": self.slack_samples / n,
            "pose_error_mean_m": self.est_pos / n,
            "pose_error_max_m": self.est_pos_max,
            "pose_error_max_deg": math.degrees(self.est_ang_max),
            "tracking_error_mean_px": self.track_px / n,
            "tracking_error_max_px": self.track_px_max,
            "feature_error_max": self.e_max,
            "corrections": self.corrections,
            "stability_lost_fraction": (
                self.stab_lost / self.stab_checks if self.stab_checks else None
            ),
            "stability_min_eig": self.min_eig if self.stab_checks else None,
            "start_cable_length_m": self.start_lengths,
            "start_tension_N": self.start_tensions,
        }


class _TrackingEnding(RunEnding):
    """The Simulator monitor of a tracking run: lap statistics, lap counting
    and the failures (target out of view, Π > 0 lost too long, a tension
    over the limit, a non-finite or runaway platform). Checks once per
    control period; Π every stability_check_period_s."""

    def __init__(self, scenario: TrackingScenario, h: TrackingHandles, diagram, on_lap):
        super().__init__(diagram, scenario.control_period)
        self.s, self.h, self.on_lap = scenario, h, on_lap
        self.next_stability = 0.0
        self.unstable_since = None
        self.reached_laps = False
        self.counter = LapCounter(scenario.track.start_phase)
        self.laps: list[dict] = []
        self.current = None
        self.pose_error_sum, self.samples = 0.0, 0
        self.checks = FailureChecks(
            scenario.end.max_speed_m_per_s,
            scenario.tension_limit_N or h.models.true_robot.max_tension,
            scenario.end.target_lost_timeout_s,
        )
        self.tau_t = scenario.tca.tau_threshold_N
        self.f_px = scenario.camera.intrinsics.fx
        self.s_star = h.s_desired

    def _context(self, system, root):
        return system.GetMyContextFromRoot(root)

    def check(self, root, t):
        h = self.h
        pc = self._context(h.plant, root)
        x = pc.get_continuous_state_vector().CopyToVector()
        tau = h.plant.tension_output.Eval(pc)
        if self.current is None:
            self.current = _LapStatistics(
                0,
                t,
                h.winches.cable_length_output.Eval(self._context(h.winches, root)),
                tau,
            )
        fc = self._context(h.feature_extraction, root)
        visible = h.feature_extraction.visible_output.Eval(fc)[0] > 0.5
        failure = self.checks.check(t, x, tau, visible)
        if failure:
            return self.fail(failure)
        # Statistics of this sample.
        # Once a control period: scalar arithmetic where numpy's calls on
        # 3-vectors cost more than the numbers.
        # The two poses from their states (the plant's, the estimator's state
        # output ports) rather than as RigidTransforms: the angle between
        # them from the quaternions, 2 acos |q̂ · q| (both unit up to
        # rounding, normalised here).
        ec = self._context(h.estimator, root)
        q, p = x[0:4].tolist(), x[4:7].tolist()
        q_hat = h.estimator.quat_WP_hat_output.Eval(ec).tolist()
        p_hat = h.estimator.p_WP_hat_output.Eval(ec).tolist()
        e_pos = math.dist(p_hat, p)
        dot = sum(a * b for a, b in zip(q_hat, q, strict=True))
        norms = math.sqrt(sum(a * a for a in q_hat) * sum(b * b for b in q))
        e_ang = 2.0 * math.acos(min(1.0, abs(dot) / norms))
        s = h.feature_extraction.features_output.Eval(fc)
        e = s - self.s_star
        e_norm = math.sqrt(float(e @ e))
        e_px = self.f_px * math.hypot(e[3], e[4])
        corrected = False
        if h.fixed_extraction is not None:
            corrected = (
                h.fixed_extraction.visible_output.Eval(
                    self._context(h.fixed_extraction, root)
                )[0]
                > 0.5
            )
        n_slack = int((tau < self.tau_t).sum())
        self.pose_error_sum += e_pos
        self.samples += 1
        self.current.add(tau, n_slack, e_pos, e_ang, e_px, e_norm, corrected)
        if t >= self.next_stability:
            self.next_stability = t + self.s.stability_check_period_s
            min_eig = h.monitor.stability_output.Eval(self._context(h.monitor, root))[0]
            self.current.add_stability(min_eig)
            if not min_eig > 0.0:
                if self.unstable_since is None:
                    self.unstable_since = t
                if t - self.unstable_since > self.s.stability_lost_timeout_s:
                    return self.fail(
                        f"stability lost: Π > 0 (eq. 10) lost for more than "
                        f"{self.s.stability_lost_timeout_s:g} s (since t = "
                        f"{self.unstable_since:.2f} s, "
                        f"{int(np.sum(tau >= self.tau_t))} cables taut)"
                    )
            else:
                self.unstable_since = None
        # Laps.
        phase = h.track.phase(t)
        if self.counter.update(phase):
            self.laps.append(self.current.summary(t, complete=True))
            lengths = h.winches.cable_length_output.Eval(self._context(h.winches, root))
            self.current = _LapStatistics(self.counter.laps, t, lengths, tau)
            self.on_lap(self.laps)
            if self.s.laps is not None and self.counter.laps >= self.s.laps:
                self.reached_laps = True
                return self.done("laps completed")
        return EventStatus.DidNothing()

    def finish(self, t: float) -> None:
        """Counts a lap completed after the last check (the run's end)."""
        if self.current is not None and self.counter.update(self.h.track.phase(t)):
            self.laps.append(self.current.summary(t, complete=True))
            self.current = None

    def partial_lap(self, t):
        if self.current is None or self.current.n == 0:
            return None
        return self.current.summary(t, complete=False)


def slack_accumulation(laps: list[dict]) -> dict:
    """Per-lap drift of the cable lengths and tensions at the lap starts
    (least-squares slope over complete laps): the slack accumulation."""
    starts = [lap for lap in laps if lap.get("start_cable_length_m")]
    if len(starts) < 3:
        return {}
    k = np.array([lap["lap"] for lap in starts], float)
    L = np.array([lap["start_cable_length_m"] for lap in starts])
    tau = np.array([lap["start_tension_N"] for lap in starts])
    # Skip lap 0 (the start transient, from rest to the tracking lag).
    k, L, tau = k[1:], L[1:], tau[1:]
    A = np.stack([k, np.ones_like(k)], axis=1)
    dl = np.linalg.lstsq(A, L, rcond=None)[0][0]
    dtau = np.linalg.lstsq(A, tau, rcond=None)[0][0]
    return {
        "cable_length_drift_mm_per_lap": (1e3 * dl).tolist(),
        "lap_start_tension_drift_N_per_lap": dtau.tolist(),
        "lap_start_tension_N_first": tau[0].tolist(),
        "lap_start_tension_N_last": tau[-1].tolist(),
    }


def setup_tracking(
    scenario: TrackingScenario, out=None, models=None, label=None
) -> tuple[RunSetup, TrackingHandles, dict]:
    """Builds a tracking scenario's diagram and its Simulator at the settled
    initial state, for the run harness. With `out`, the signals are streamed
    to out/signals and the laps written to out/laps.json as they complete.
    Returns (RunSetup, TrackingHandles, metrics): the metrics dict is filled
    on the way out of the run (see `simulate_tracking`)."""
    scenario = scenario.resolved()
    out = Path(out) if out is not None else None
    signals_dir = out / "signals" if out is not None else None
    diagram, h = make_tracking_diagram(scenario, models=models, signals_dir=signals_dir)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    x0 = settled_state(without_pacing(scenario), h.models.true_robot, h.initial_lengths)
    h.plant.GetMyMutableContextFromRoot(root).SetContinuousState(x0)

    def on_lap(laps):
        if out is not None:
            write_json(out / "laps.json", {"laps": laps})

    ending = _TrackingEnding(scenario, h, diagram, on_lap)
    on_lap([])  # laps.json exists from the start
    metrics = {}

    def finish_laps(outcome: Outcome) -> dict:
        t_end = outcome.sim_time_s
        if outcome.status == "ok":
            ending.finish(t_end)
        laps = list(ending.laps)
        partial = ending.partial_lap(t_end)
        if partial is not None:
            laps.append(partial)
        on_lap(laps)
        fields = _tracking_fields(scenario, h, ending, outcome)
        metrics.update(
            {k: v for k, v in outcome.to_dict().items() if k != "failure"}, **fields
        )
        return fields

    setup = RunSetup(
        simulator,
        scenario.duration_s,
        label or "tracking",
        monitor=ending,
        sink=StreamedSignals(h.logger),
        slices=1000,
        on_exit=[finish_laps],
    )
    return setup, h, metrics


def _tracking_fields(scenario, h, ending, outcome: Outcome) -> dict:
    completed = ending.counter.laps
    wall, cpu, t_end = outcome.wall_time_s, outcome.cpu_time_s, outcome.sim_time_s
    period = h.track.lap_period
    return {
        "failure_reason": outcome.failure,
        "laps_completed": completed,
        "failure_lap": completed + 1 if outcome.status == "failed" else None,
        "laps_requested": scenario.laps,
        "tca_enabled": scenario.tca.enabled,
        "fixed_tag": scenario.fixed_tag.enabled,
        "lap_period_s": period,
        "track_perimeter_m": h.track.perimeter,
        "wall_time_per_lap_s": wall * period / t_end if t_end > 0 else None,
        "extrapolated_wall_time_700_laps_min": (
            700 * wall * period / t_end / 60 if t_end > 0 else None
        ),
        "pose_error_mean_m": ending.pose_error_sum / max(ending.samples, 1),
        "cpu_time_per_lap_s": cpu * period / t_end if t_end > 0 else None,
        "chunks_written": h.logger.num_chunks if h.logger is not None else 0,
        **slack_accumulation(ending.laps),
    }


def simulate_tracking(scenario: TrackingScenario, out=None, models=None, label=None):
    """Builds and simulates a tracking scenario. With `out`, the signals are
    streamed to out/signals and the laps written to out/laps.json as they
    complete. Returns (metrics dict, TrackingHandles): the metrics are
    harness.Outcome's fields ("failure" named "failure_reason") and the
    laps'."""
    setup, h, metrics = setup_tracking(scenario, out, models, label)
    simulate_to_outcome(setup)
    return metrics, h


def run_tracking(scenario: TrackingScenario, out) -> dict:
    """Simulates a tracking scenario into the run directory `out`:
    meta.json (status, as closed_loop.run), signals/chunk_*.npz, laps.json
    and metrics.json. Returns the metrics (`simulate_tracking`); for a run
    interrupted before its loop, only status, failure_reason, signal and
    sim_time_s."""
    scenario = scenario.resolved()
    scenario.validate()
    models = make_models(scenario)
    metrics = {}

    def prepare(run_dir: RunDirectory) -> RunSetup:
        run_dir.meta.update(**models.to_meta(), gravity=GRAVITY_W.tolist())
        run_dir.write_meta()
        setup, _, filled = setup_tracking(scenario, out=run_dir.path, models=models)

        def write_metrics(outcome):
            metrics.update(filled)
            write_json(run_dir.path / "metrics.json", metrics)

        setup.on_exit.append(write_metrics)
        return setup

    run_dir = run_to_directory(
        out, "tracking", scenario.to_dict(), scenario.seed, prepare
    )
    if not metrics:  # interrupted before the simulation loop
        meta = run_dir.meta
        metrics.update(
            status=meta["status"],
            failure_reason=meta["failure"],
            signal=meta.get("signal"),
            sim_time_s=meta["sim_time_s"],
        )
    return metrics
