"""The one run harness: what `run`, `tracking` and `plant-demo` share.

A run is a `RunSetup` (a Simulator whose context holds the initial state, the
simulated time to reach, a `RunEnding` monitor, a signal sink and the steps
to take on the way out), simulated to an `Outcome` by `simulate_to_outcome`:

- "ok": the loop reached the end time, or the monitor ended it (converged,
  laps completed);
- "failed": the monitor found a failure (its one-sentence reason), or a
  block raised (its message, and the traceback in `error`);
- "interrupted": SIGINT, or SIGTERM within `sigterm_interrupts` (`signal`
  says which).

On every way out the sink is closed, keeping the signals logged so far, and
the final writes are made with SIGINT and SIGTERM ignored, so that a second
Ctrl-C cannot leave a run half written. `run_to_directory` does the same
into a run directory, from the moment the directory is made: the one place
that makes a run directory, writes its signals and ends its meta.json.

While the loop runs, the Simulator's monitor is the harness's own
(`LoopMonitor`): after every integrator step it calls the sink's step hook
(a log without events keeps the step's end) and the run's RunEnding, and
about once a second of wall time (STREAM_PERIOD_S) it has the sink
write a chunk, beats the run directory's heartbeat and asks the `Watchdog`
whether the run is too slow to go on. A run paced on purpose (the
simulator's target_realtime_rate > 0) is paced here, in Python sleeps of at
most PACING_SLEEP_S, instead of in Drake's C++ sleeps, which no signal
handler can cut short: SIGINT and SIGTERM stop it at once, whatever its
pacing. Pacing changes no step of the integrator, and neither does the
monitor.
"""

import collections
import contextlib
import copy
import dataclasses
import math
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pydrake.systems.framework import EventStatus
from tqdm import tqdm

from cdpr_drake.simulation.run_dir import RunDirectory
from cdpr_drake.simulation.signals import SignalSink


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that a run catches it where it
    catches Ctrl-C and keeps what it has simulated. Exit status 143."""


# The conventional exit status of a process ended by a signal: 128 + signal.
EXIT_STATUS = {"SIGINT": 130, "SIGTERM": 143}


def interrupt_signal(e: BaseException) -> str:
    """The signal behind an interrupt: "SIGTERM" for Terminated, else "SIGINT"."""
    return "SIGTERM" if isinstance(e, Terminated) else "SIGINT"


def interrupt_reason(signal_name: str) -> str:
    """meta.json's failure text of a run ended by SIGINT or SIGTERM."""
    if signal_name == "SIGTERM":
        return "terminated by SIGTERM"
    return "interrupted by the user (SIGINT)"


@contextlib.contextmanager
def sigterm_interrupts():
    """Within the block, SIGTERM raises Terminated (a KeyboardInterrupt);
    the previous handler is restored after. Does nothing off the main thread,
    where Python cannot install signal handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated("terminated by SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_ignored():
    """Within the block, SIGINT and SIGTERM are ignored: for the last writes
    of a run, so that a second Ctrl-C cannot leave meta.json saying
    "running"."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {
        s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


class Progress:
    """A progress bar (tqdm) on a terminal: the simulated seconds done of
    `total`, the rate in simulated seconds per wall second and the time
    left. Silent when `stream` (stderr by default) is not a terminal: logs,
    CI, a worker process, a pipe. `update` takes the value reached."""

    def __init__(self, total: float, label: str, stream=None):
        self.total = total
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.bar = None
        if not self.enabled:
            return
        known = math.isfinite(total) and total > 0
        bar_format = (
            "{desc} {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated "
            "[{elapsed}<{remaining}, {rate_noinv_fmt}]"
            if known
            else "{desc} {n:.2f} s simulated [{elapsed}, {rate_noinv_fmt}]"
        )
        self.bar = tqdm(
            total=total if known else None,
            desc=label,
            file=self.stream,
            unit="s sim",
            bar_format=bar_format,
            dynamic_ncols=True,
        )

    def update(self, value: float) -> None:
        if self.bar is None:
            return
        value = max(value, 0.0)
        if self.bar.total is not None:
            value = min(value, self.bar.total)
        self.bar.update(value - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def advance(
    simulator,
    t_final: float,
    label: str = "simulating",
    slices: int = 100,
    sink: SignalSink | None = None,
) -> None:
    """AdvanceTo(t_final) in `slices` equal slices of simulated time, showing
    progress on a terminal and telling `sink` after each slice. The slices'
    ends are times the integrator stops at, so a run keeps its count."""
    bar = Progress(t_final, label)
    t0 = simulator.get_context().get_time()
    try:
        for k in range(1, slices + 1):
            t = t0 + (t_final - t0) * k / slices
            status = simulator.AdvanceTo(t)
            bar.update(simulator.get_context().get_time())
            if sink is not None:
                sink.advanced(simulator.get_context())
            if status.reason() == status.ReturnReason.kReachedTerminationCondition:
                break  # a monitor ended the run (e.g. converged)
    finally:
        bar.close()


class FailureChecks:
    """The failures every closed-loop run watches for, shared by the E-type
    runs and the tracking runs: a state that is not finite, a platform faster
    than `max_speed` (unstable), a tension above `max_tension`, and the target
    out of sight for longer than `lost_timeout`. `check` returns the one
    sentence for meta.json, or None."""

    def __init__(self, max_speed: float, max_tension: float, lost_timeout: float):
        self.max_speed = max_speed
        self.max_tension = max_tension
        self.lost_timeout = lost_timeout
        self.lost_since = None

    def check(self, t: float, x, tau, visible: bool) -> str | None:
        x = np.asarray(x, dtype=float)
        if not np.isfinite(x).all():
            return "the platform state is not finite"
        v = x[10:13]
        speed = math.sqrt(float(v @ v))  # np.linalg.norm, without its overhead
        if speed > self.max_speed:
            return (
                f"the platform is unstable: it moved at {speed:.2f} m/s at t = "
                f"{t:.2f} s, above end.max_speed_m_per_s = {self.max_speed:g}"
            )
        if np.max(tau) > self.max_tension:
            i = int(np.argmax(tau))
            return (
                f"tension limit: C{i + 1} reached {tau[i]:.1f} N at t = {t:.2f} s, "
                f"above the cable's limit of {self.max_tension:g} N"
            )
        if visible:
            self.lost_since = None
            return None
        self.lost_since = t if self.lost_since is None else self.lost_since
        if t - self.lost_since > self.lost_timeout:
            return (
                f"target out of view: the tag was out of sight for more than "
                f"{self.lost_timeout:g} s (since t = {self.lost_since:.2f} s)"
            )
        return None


class RunEnding:
    """The base of the Simulator monitors that end a run before its end
    time: failed (`fail`, whose reason is kept in `failure`) or done
    (`done`: converged, laps completed). A monitor is called after every
    integrator step; this one calls `check(root_context, t)` once every
    `period` s of simulated time (a control period) and does nothing in
    between."""

    def __init__(self, diagram, period: float):
        self.diagram = diagram
        self.period = period
        self.next_check = 0.0
        self.failure = None

    def __call__(self, root_context):
        t = root_context.get_time()
        if t < self.next_check:
            return EventStatus.DidNothing()
        self.next_check = t + self.period
        return self.check(root_context, t)

    def check(self, root_context, t: float):
        """Returns the EventStatus of this check (a subclass's checks)."""
        return EventStatus.DidNothing()

    def fail(self, message: str):
        """Ends the run as failed, with `message` as meta.json's reason."""
        self.failure = message
        return EventStatus.Failed(self.diagram, message)

    def done(self, reason: str):
        """Ends the run as ok before its end time."""
        return EventStatus.ReachedTermination(self.diagram, reason)


# How often, in wall time, a running run writes a chunk and its heartbeat.
STREAM_PERIOD_S = 1.0
# The longest sleep of a paced run: how late a signal may stop it.
PACING_SLEEP_S = 0.1


@dataclasses.dataclass
class Watchdog:
    """The floor of a run's speed: a run that simulates less than
    `min_real_time_factor` simulated seconds per wall second over the last
    `window_s` s of wall time ends "failed", with the likely cause. The
    default floor, a hundredth of real time over half a minute, is far
    below every run of the project, rendered camera included (`make bench`
    measures how far), so it fires only on a run that would take days:
    stiff cables, a tiny step or huge rates. A run paced on purpose is not
    watched, and neither is one that is slow for want of the CPU: the run
    must also simulate less than the floor per second of its own CPU time,
    having had at least `min_cpu_s` of it in the window, so that a process
    suspended (Ctrl-Z, a laptop asleep) or starved by others is not failed."""

    min_real_time_factor: float = 0.01
    window_s: float = 30.0
    min_cpu_s: float = 1.0

    def cause(self, dt_sim: float, steps: int, events: int) -> str:
        """The likely cause of a slow window in which the integrator took
        `steps` steps and the Simulator handled `events` events."""
        if dt_sim > 0 and events / dt_sim > 1.0e4:
            return (
                f"{events / dt_sim:.3g} events per simulated second: a control, "
                "camera, tension-sensor or log rate far too high"
            )
        if steps > 0 and dt_sim / steps < 1.0e-5:
            return (
                f"integrator steps of {dt_sim / steps:.2g} s on average: cables "
                "too stiff or too damped for the integrator (EA, damping), or a "
                "tiny simulator max_step_size"
            )
        return (
            "slow steps: a large rendered image, huge rates, or a machine too "
            "busy to run it"
        )


class LoopMonitor:
    """The Simulator monitor of a run, set by `simulate_to_outcome`: the
    run's RunEnding (if any) after every step, the stream (sink.stream and
    run_dir.heartbeat) and the watchdog about once every STREAM_PERIOD_S of
    wall time, and the pacing of a paced run. `failure` is the reason of a
    failure it (or the RunEnding) ended the run with."""

    def __init__(self, simulator, setup: "RunSetup", run_dir=None):
        self.simulator = simulator
        self.integrator = simulator.get_integrator()
        self.system = simulator.get_system()
        self.ending = setup.monitor
        self.sink = setup.sink
        self.on_step = None  # the sink's step hook, from `start`
        self.run_dir = run_dir
        self.rate = simulator.get_target_realtime_rate()
        if self.rate > 0:
            simulator.set_target_realtime_rate(0.0)  # paced here instead
        self.watchdog = setup.watchdog if self.rate <= 0 else None
        self.period = setup.stream_period_s
        self.own_failure = None
        self.wall0 = None

    @property
    def failure(self) -> str | None:
        if self.own_failure is not None:
            return self.own_failure
        return self.ending.failure if self.ending is not None else None

    def _counts(self) -> tuple[int, int]:
        s = self.simulator
        events = (
            s.get_num_publishes()
            + s.get_num_discrete_updates()
            + s.get_num_unrestricted_updates()
        )
        return self.integrator.get_num_steps_taken(), events

    def start(self) -> None:
        """Starts the clocks and the sink: call after Simulator.Initialize."""
        self.sink.start(self.simulator)
        self.on_step = self.sink.step_hook()
        self.wall0 = time.perf_counter()
        self.t0 = self.simulator.get_context().get_time()
        self.next_stream = self.wall0 + self.period
        self.window = collections.deque(
            [(self.wall0, self.t0, time.process_time(), *self._counts())]
        )

    def stream(self, root_context) -> None:
        """Writes what the sink has new, and the heartbeat."""
        self.sink.stream(root_context)
        if self.run_dir is not None:
            self.run_dir.heartbeat(root_context.get_time(), self.sink.samples)

    def __call__(self, root_context):
        if self.on_step is not None:
            self.on_step(root_context)  # first: a step that ends the run counts
        if self.ending is not None:
            status = self.ending(root_context)
            if status.severity() != EventStatus.Severity.kDidNothing:
                return status
        if self.wall0 is None:
            return EventStatus.DidNothing()  # Initialize's call
        now = time.perf_counter()
        if self.rate > 0:
            now = self._pace(root_context, now)
        if now >= self.next_stream:
            self.next_stream = now + self.period
            self.stream(root_context)
            if self.watchdog is not None:
                failure = self._watch(root_context.get_time(), now)
                if failure is not None:
                    self.own_failure = failure
                    return EventStatus.Failed(self.system, failure)
        return EventStatus.DidNothing()

    def _pace(self, root_context, now: float) -> float:
        """Sleeps until the wall clock is at the simulated time / rate, in
        short sleeps (a signal's handler runs between them), streaming on
        the way. Returns the wall time after."""
        due = self.wall0 + (root_context.get_time() - self.t0) / self.rate
        while now < due:
            time.sleep(min(due - now, PACING_SLEEP_S))
            now = time.perf_counter()
            if now >= self.next_stream:
                self.next_stream = now + self.period
                self.stream(root_context)
        return now

    def _watch(self, t: float, now: float) -> str | None:
        w = self.watchdog
        window = self.window
        window.append((now, t, time.process_time(), *self._counts()))
        while len(window) > 2 and window[1][0] <= now - w.window_s:
            window.popleft()
        wall_then, t_then, cpu_then, steps_then, events_then = window[0]
        wall, cpu, dt = now - wall_then, window[-1][2] - cpu_then, t - t_then
        if wall < w.window_s or cpu < w.min_cpu_s:
            return None
        rate = dt / wall
        if rate >= w.min_real_time_factor or dt / cpu >= w.min_real_time_factor:
            return None
        steps, events = window[-1][3] - steps_then, window[-1][4] - events_then
        return (
            f"too slow: {t - t_then:.3g} s simulated in the last {wall:.0f} s of "
            f"wall time ({rate:.2g}x real time, below the watchdog's floor of "
            f"{w.min_real_time_factor:g}x) at t = {t:.4g} s; likely cause: "
            + w.cause(t - t_then, steps, events)
        )


def without_pacing(scenario):
    """`scenario` itself, or, if its simulator is paced
    (simulator.target_realtime_rate > 0), a shallow copy whose simulator is
    not: for the settling before the loop (settled_state), which pacing is
    not meant for and where a paced Drake Simulator would sleep in C++, deaf
    to SIGINT and SIGTERM. Pacing changes no value."""
    if not scenario.simulator.target_realtime_rate > 0:
        return scenario
    config = copy.copy(scenario.simulator)
    config.target_realtime_rate = 0.0
    unpaced = copy.copy(scenario)
    unpaced.simulator = config
    return unpaced


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


@dataclasses.dataclass
class Outcome:
    """How a run ended: the fields meta.json gets (`to_dict`)."""

    # "ok", "failed" or "interrupted".
    status: str = "ok"
    # One sentence saying why a run failed or was interrupted; None if ok.
    failure: str | None = None
    sim_time_s: float = 0.0
    # Of the simulation loop alone (Simulator.Initialize excluded).
    wall_time_s: float = 0.0
    # CPU time too: on a shared machine the wall time measures the load.
    cpu_time_s: float = 0.0
    num_derivative_evaluations: int = 0
    # "SIGINT" or "SIGTERM" for an interrupted run.
    signal: str | None = None
    # The traceback of an exception that was not a monitor's failure.
    error: str | None = None
    # The run's own fields (convergence, laps, the camera video, ...).
    fields: dict = dataclasses.field(default_factory=dict)

    @property
    def real_time_factor(self) -> float | None:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else None

    @property
    def exit_status(self) -> int:
        return exit_status(self.to_dict())

    def set_interrupted(self, e: KeyboardInterrupt, before_loop: bool = False) -> None:
        """Records an interrupt (Ctrl-C, or SIGTERM raised as Terminated)."""
        self.status, self.signal = "interrupted", interrupt_signal(e)
        self.failure = interrupt_reason(self.signal)
        if before_loop:
            self.failure += ", before the simulation loop"

    def set_failed(self, e: Exception, monitor=None) -> None:
        """Records the exception that ended the loop; call it in the except
        block. A monitor's failure (a RunEnding's or a LoopMonitor's
        `failure`) is its reason; any other exception gives its message and
        keeps its traceback in `error`."""
        self.status = "failed"
        if monitor is not None and monitor.failure is not None:
            self.failure = monitor.failure
        else:
            self.failure = _one_line(e)
            self.error = traceback.format_exc()

    def to_dict(self) -> dict:
        d = {
            "status": self.status,
            "failure": self.failure,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            "cpu_time_s": self.cpu_time_s,
            "num_derivative_evaluations": self.num_derivative_evaluations,
        }
        if self.signal is not None:
            d["signal"] = self.signal
        if self.error is not None:
            d["error"] = self.error
        return {**d, **self.fields}


def exit_status(outcome: dict) -> int:
    """The exit status of a run from its meta.json (or any dict with its
    "status" and "signal"): 0 ok, 1 failed, 130/143 for SIGINT/SIGTERM."""
    if outcome["status"] == "interrupted":
        return EXIT_STATUS[outcome.get("signal") or "SIGINT"]
    return 0 if outcome["status"] == "ok" else 1


@dataclasses.dataclass
class RunSetup:
    """What `simulate_to_outcome` simulates."""

    # A Simulator of the run's diagram, configured, its context holding the
    # initial state (not yet initialised).
    simulator: object
    # The simulated time to reach, unless the monitor ends the run first.
    duration_s: float
    # The progress bar's label.
    label: str = "simulating"
    # The run-ending monitor, set on the simulator; None for none.
    monitor: RunEnding | None = None
    # Where the signals go (signals.SignalSink).
    sink: SignalSink = dataclasses.field(default_factory=SignalSink)
    # AdvanceTo in this many equal slices (see `advance`).
    slices: int = 100
    # The speed floor (None: none); a paced run has none.
    watchdog: Watchdog | None = dataclasses.field(default_factory=Watchdog)
    # How often, in wall time, the sink writes a chunk and the heartbeat beats.
    stream_period_s: float = STREAM_PERIOD_S
    # Steps of the way out, in order, after the sink is closed, with signals
    # ignored: each is called with the Outcome and returns a dict of fields
    # to add to it (or None).
    on_exit: list[Callable[[Outcome], dict | None]] = dataclasses.field(
        default_factory=list
    )


def simulate_to_outcome(
    setup: RunSetup, run_dir: RunDirectory | None = None
) -> tuple[Outcome, dict | None]:
    """Initialises the setup's Simulator and advances it to its duration
    (or until its monitor ends the run), streaming the signals as it goes
    (`LoopMonitor`), then, on every way out and with SIGINT and SIGTERM
    ignored: closes the sink, writes the signals it returns to run_dir's
    signals.npz, takes the on_exit steps and ends run_dir's meta.json with
    the outcome. Returns (Outcome, the sink's signals or None).

    An interrupt is caught as a KeyboardInterrupt: Ctrl-C, or SIGTERM if the
    caller is within `sigterm_interrupts`."""
    simulator = setup.simulator
    monitor = LoopMonitor(simulator, setup, run_dir)
    simulator.set_monitor(monitor)
    outcome = Outcome()
    loop_start = cpu_start = None
    try:
        simulator.Initialize()
        loop_start, cpu_start = time.perf_counter(), time.process_time()
        monitor.start()
        advance(simulator, setup.duration_s, setup.label, setup.slices, setup.sink)
    except KeyboardInterrupt as e:
        outcome.set_interrupted(e)
    except Exception as e:  # a failed run keeps its signals, whatever failed
        outcome.set_failed(e, monitor)
    if loop_start is not None:
        outcome.wall_time_s = time.perf_counter() - loop_start
        outcome.cpu_time_s = time.process_time() - cpu_start
    root = simulator.get_context()
    outcome.sim_time_s = root.get_time()
    outcome.num_derivative_evaluations = (
        simulator.get_integrator().get_num_derivative_evaluations()
    )
    with signals_ignored():
        signals = setup.sink.close(root)
        if run_dir is not None and signals is not None:
            run_dir.write_signals(signals)
        outcome.fields["samples"] = setup.sink.samples
        for step in setup.on_exit:
            outcome.fields.update(step(outcome) or {})
        if run_dir is not None:
            _finish(run_dir, outcome)
    return outcome, signals


def _finish(run_dir: RunDirectory, outcome: Outcome) -> None:
    fields = outcome.to_dict()
    run_dir.finish(fields.pop("status"), fields.pop("failure"), **fields)


def run_to_directory(
    out,
    experiment: str,
    config: dict,
    seed: int,
    prepare: Callable[[RunDirectory], RunSetup],
) -> RunDirectory:
    """Makes the run directory `out` (locked by this process and emptied,
    run_dir.RunDirectory; meta.json says "running" from then on), then
    `prepare(run_dir)` builds the run (it may add to run_dir.meta) and
    `simulate_to_outcome` simulates it into the directory; SIGTERM is raised
    as an interrupt all along. The lock is released on the way out. Returns
    the RunDirectory, whose meta holds the outcome.

    A directory another run holds, or a folder that is not a run directory,
    is refused (ConfigError) before anything is written. Before the
    simulation loop, an interrupt ends the run "interrupted" (no signals)
    and any other exception ends it "failed" and is raised again, so that
    bad input found late still exits 2 with its one line."""
    run_dir = RunDirectory(Path(out), experiment, config, seed)
    try:
        with sigterm_interrupts():
            try:
                setup = prepare(run_dir)
            except KeyboardInterrupt as e:
                with signals_ignored():
                    outcome = Outcome()
                    outcome.set_interrupted(e, before_loop=True)
                    _finish(run_dir, outcome)
                return run_dir
            except BaseException as e:
                with signals_ignored():
                    run_dir.finish("failed", _one_line(e), error=traceback.format_exc())
                raise
            simulate_to_outcome(setup, run_dir)
    finally:
        run_dir.release()
    return run_dir
