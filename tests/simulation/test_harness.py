"""The run harness on a diagram of its own (an integrator of a constant):
every way out of the loop (ok, done early, a monitor's failure, an exception
from a block, SIGINT, SIGTERM) gives its Outcome, closes the sink once with
the signals ignored, takes the steps of the way out in order, and, into a
run directory, ends meta.json with the outcome."""

import dataclasses
import json
import os
import signal
import threading
import time

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from cdpr_drake.simulation.harness import (
    EXIT_STATUS,
    Outcome,
    RunEnding,
    RunSetup,
    Terminated,
    Watchdog,
    exit_status,
    run_to_directory,
    sigterm_interrupts,
    simulate_to_outcome,
)
from cdpr_drake.simulation.run_dir import read_run
from cdpr_drake.simulation.signals import SignalSink


class RaiseAt(LeafSystem):
    """A block that raises ValueError in a publish event at `t_raise`."""

    def __init__(self, t_raise):
        super().__init__()
        self.t_raise = t_raise
        self.DeclarePeriodicPublishEvent(0.1, 0.0, self._publish)

    def _publish(self, context):
        if context.get_time() >= self.t_raise - 1e-12:
            raise ValueError("the block gave up\n  at this time")
        return EventStatus.Succeeded()


def _diagram(t_raise=None):
    """x' = 1 from x = 0; returns (diagram, integrator)."""
    b = DiagramBuilder()
    one = b.AddSystem(ConstantVectorSource([1.0]))
    integrator = b.AddSystem(Integrator(1))
    b.Connect(one.get_output_port(), integrator.get_input_port())
    if t_raise is not None:
        b.AddSystem(RaiseAt(t_raise))
    return b.Build(), integrator


class Recorder(SignalSink):
    """Keeps x after every slice; `close` returns them and notes the
    handlers of SIGINT and SIGTERM at that moment. `interrupt_at` slice k
    raises what `interrupt` says."""

    def __init__(self, integrator, interrupt_at=None, interrupt=None):
        self.integrator = integrator
        self.interrupt_at, self.interrupt = interrupt_at, interrupt
        self.x, self.closed, self.handlers = [], 0, None

    def advanced(self, root_context):
        c = self.integrator.GetMyContextFromRoot(root_context)
        self.x.append(c.get_continuous_state_vector()[0])
        if len(self.x) == self.interrupt_at:
            self.interrupt()

    def close(self, root_context):
        self.closed += 1
        self.handlers = (
            signal.getsignal(signal.SIGINT),
            signal.getsignal(signal.SIGTERM),
        )
        return {"t": np.arange(len(self.x)), "x": np.array(self.x)}


class Threshold(RunEnding):
    """Ends the run when x passes `x_end`: failed, or done if `done_ok`."""

    def __init__(self, diagram, integrator, x_end, done_ok=False):
        super().__init__(diagram, period=0.05)
        self.integrator, self.x_end, self.done_ok = integrator, x_end, done_ok
        self.checks = []

    def check(self, root_context, t):
        self.checks.append(t)
        c = self.integrator.GetMyContextFromRoot(root_context)
        if c.get_continuous_state_vector()[0] > self.x_end:
            if self.done_ok:
                return self.done("far enough")
            return self.fail(f"x passed {self.x_end:g} at t = {t:.2f} s")
        return EventStatus.DidNothing()


def _setup(duration=1.0, monitor=None, t_raise=None, **sink):
    diagram, integrator = _diagram(t_raise)
    if callable(monitor):
        monitor = monitor(diagram, integrator)
    simulator = Simulator(diagram)
    # Fixed steps of 0.01 s: the monitor sees known times.
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=0.01),
        simulator,
    )
    return RunSetup(
        simulator,
        duration,
        "test",
        monitor=monitor,
        sink=Recorder(integrator, **sink),
        slices=10,
    )


def test_an_ok_run_closes_its_sink_once_with_signals_ignored():
    steps = []
    setup = _setup()
    setup.on_exit = [
        lambda o: steps.append(("first", o.status)) or {"a": 1},
        lambda o: steps.append(("second", o.fields["a"])),
    ]
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "ok" and outcome.failure is None
    assert outcome.sim_time_s == pytest.approx(1.0)
    assert outcome.num_derivative_evaluations > 0
    assert outcome.wall_time_s > 0 and outcome.real_time_factor > 0
    assert outcome.signal is None and outcome.error is None
    assert outcome.exit_status == 0
    sink = setup.sink
    assert sink.closed == 1
    np.testing.assert_allclose(signals["x"], np.arange(1, 11) / 10)
    if threading.current_thread() is threading.main_thread():
        assert sink.handlers == (signal.SIG_IGN, signal.SIG_IGN)
    assert steps == [("first", "ok"), ("second", 1)]
    d = outcome.to_dict()
    assert d["a"] == 1 and "signal" not in d and "error" not in d
    assert list(d)[:7] == [
        "status",
        "failure",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "cpu_time_s",
        "num_derivative_evaluations",
    ]


def test_a_monitor_checks_once_a_period_and_fails_with_its_reason():
    setup = _setup(monitor=lambda d, i: Threshold(d, i, 0.42))
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "failed"
    checks = np.array(setup.monitor.checks)
    # At the first check past x = 0.42, one period (0.05 s) at most later.
    assert outcome.sim_time_s == checks[-1]
    assert 0.42 < checks[-1] <= 0.47 + 1e-9 and checks[-2] <= 0.42
    assert outcome.failure == f"x passed 0.42 at t = {checks[-1]:.2f} s"
    assert outcome.error is None  # a monitor's failure is no crash
    assert outcome.exit_status == 1
    assert np.all(np.diff(checks) >= 0.05 - 1e-12)
    assert setup.sink.closed == 1 and len(signals["x"]) == 4  # slices kept


def test_a_monitor_may_end_a_run_early_and_ok():
    setup = _setup(monitor=lambda d, i: Threshold(d, i, 0.42, done_ok=True))
    outcome, _ = simulate_to_outcome(setup)
    assert outcome.status == "ok" and outcome.failure is None
    assert outcome.sim_time_s == setup.monitor.checks[-1]
    assert 0.42 < outcome.sim_time_s < 1.0


def test_an_exception_from_a_block_fails_with_its_message_and_traceback():
    setup = _setup(t_raise=0.3)
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "failed"
    assert outcome.failure == "the block gave up at this time"  # one line
    assert "Traceback" in outcome.error and "ValueError" in outcome.error
    assert outcome.sim_time_s == pytest.approx(0.3, abs=1e-9)
    # The slices up to 0.3 s; the event at 0.3 s raised in the next one.
    assert len(signals["x"]) == 3 and setup.sink.closed == 1


@pytest.mark.parametrize(
    "raised, name", [(KeyboardInterrupt(), "SIGINT"), (Terminated(), "SIGTERM")]
)
def test_an_interrupt_keeps_the_signals_so_far(raised, name):
    def interrupt():
        raise raised

    setup = _setup(interrupt_at=3, interrupt=interrupt)
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "interrupted" and outcome.signal == name
    assert name in outcome.failure
    assert outcome.exit_status == EXIT_STATUS[name]
    assert outcome.sim_time_s == pytest.approx(0.3)
    assert len(signals["x"]) == 3 and setup.sink.closed == 1


def test_a_real_sigterm_is_an_interrupt_within_sigterm_interrupts():
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals need the main thread")
    setup = _setup(
        interrupt_at=2, interrupt=lambda: os.kill(os.getpid(), signal.SIGTERM)
    )
    previous = signal.getsignal(signal.SIGTERM)
    with sigterm_interrupts():
        outcome, _ = simulate_to_outcome(setup)
    assert signal.getsignal(signal.SIGTERM) == previous
    assert outcome.status == "interrupted" and outcome.signal == "SIGTERM"
    assert outcome.failure == "terminated by SIGTERM"


def test_run_to_directory_writes_the_signals_and_ends_meta(tmp_path):
    seen = {}

    def prepare(run_dir):
        seen["meta"] = json.loads((run_dir.path / "meta.json").read_text())
        run_dir.meta["extra"] = "from prepare"
        return _setup()

    run_dir = run_to_directory(tmp_path / "run", "test", {"k": 1}, 7, prepare)
    assert seen["meta"]["status"] == "running"
    meta, signals = read_run(run_dir.path)
    assert meta == run_dir.meta
    assert meta["status"] == "ok" and meta["failure"] is None
    assert meta["experiment"] == "test" and meta["seed"] == 7
    assert meta["scenario"] == {"k": 1} and meta["extra"] == "from prepare"
    assert meta["sim_time_s"] == pytest.approx(1.0)
    assert len(signals["x"]) == 10
    assert exit_status(meta) == 0


@pytest.mark.parametrize(
    "raised, name", [(KeyboardInterrupt(), "SIGINT"), (Terminated(), "SIGTERM")]
)
def test_an_interrupt_before_the_loop_ends_the_run_interrupted(tmp_path, raised, name):
    def prepare(run_dir):
        raise raised

    run_dir = run_to_directory(tmp_path, "test", {}, 0, prepare)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta == run_dir.meta
    assert meta["status"] == "interrupted" and meta["signal"] == name
    assert meta["failure"].endswith(", before the simulation loop")
    assert name in meta["failure"] and meta["sim_time_s"] == 0.0
    assert exit_status(meta) == EXIT_STATUS[name]
    assert not (tmp_path / "signals.npz").exists()


def test_an_exception_before_the_loop_ends_the_run_failed_and_is_raised(tmp_path):
    def prepare(run_dir):
        raise ValueError("cannot build")

    with pytest.raises(ValueError, match="cannot build"):
        run_to_directory(tmp_path, "test", {}, 0, prepare)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "failed" and meta["failure"] == "cannot build"
    assert "Traceback" in meta["error"]


def test_exit_status():
    assert exit_status({"status": "ok"}) == 0
    assert exit_status({"status": "failed"}) == 1
    assert exit_status({"status": "interrupted", "signal": "SIGTERM"}) == 143
    assert exit_status({"status": "interrupted", "signal": "SIGINT"}) == 130
    assert exit_status({"status": "interrupted"}) == 130
    assert Outcome().real_time_factor is None  # nothing simulated


class Sleeper(LeafSystem):
    """A block that takes `delay` s of wall time in a publish event every
    `period` s of simulated time, asleep or (`busy`) computing: a run slower
    than real time, for want of the CPU or using it."""

    def __init__(self, period, delay, busy=False):
        super().__init__()
        self.delay, self.busy = delay, busy
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        if not self.busy:
            time.sleep(self.delay)
            return EventStatus.Succeeded()
        end = time.process_time() + self.delay
        while time.process_time() < end:
            pass
        return EventStatus.Succeeded()


class Streamed(Recorder):
    """A Recorder that also notes the simulated time of every `stream`."""

    def __init__(self, integrator):
        super().__init__(integrator)
        self.streamed = []

    def stream(self, root_context):
        self.streamed.append(root_context.get_time())
        self.samples = len(self.streamed)


def _slow_setup(duration, period, delay, rate=0.0, busy=False, **kw):
    """x' = 1 with a Sleeper, in fixed steps of 0.01 s; `rate` paces it."""
    b = DiagramBuilder()
    one = b.AddSystem(ConstantVectorSource([1.0]))
    integrator = b.AddSystem(Integrator(1))
    b.Connect(one.get_output_port(), integrator.get_input_port())
    b.AddSystem(Sleeper(period, delay, busy))
    simulator = Simulator(b.Build())
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme="runge_kutta2",
            max_step_size=0.01,
            target_realtime_rate=rate,
        ),
        simulator,
    )
    return RunSetup(simulator, duration, "test", sink=Streamed(integrator), **kw)


# A floor of 1000x real time over 0.3 s of wall time (and 0.02 s of CPU, a
# share of the CPU any busy machine gives), which the slow runs here, at
# most 10x, are under.
FLOOR = Watchdog(min_real_time_factor=1000.0, window_s=0.3, min_cpu_s=0.02)


def test_the_watchdog_fails_a_run_below_its_floor_with_the_likely_cause():
    # 1 ms of CPU per 10 ms simulated: 10x real time at most.
    setup = _slow_setup(
        100.0, 0.01, 0.001, busy=True, watchdog=FLOOR, stream_period_s=0.05
    )
    outcome, _ = simulate_to_outcome(setup)
    assert outcome.status == "failed" and outcome.error is None
    assert outcome.failure.startswith("too slow: ")
    assert "below the watchdog's floor of 1000x" in outcome.failure
    assert "likely cause: " in outcome.failure
    assert 0.0 < outcome.sim_time_s < 100.0
    assert outcome.wall_time_s >= 0.3


def test_the_watchdog_spares_a_run_slow_for_want_of_the_cpu():
    # 2x real time, asleep: as if suspended, or starved by other processes.
    floor = dataclasses.replace(FLOOR, min_cpu_s=0.1)
    setup = _slow_setup(1.0, 0.01, 0.005, watchdog=floor, stream_period_s=0.05)
    outcome, _ = simulate_to_outcome(setup)
    assert outcome.status == "ok"
    assert outcome.wall_time_s >= 0.3 and outcome.cpu_time_s < 0.1


def test_no_watchdog_for_a_paced_run_and_the_same_signals():
    paced = _slow_setup(0.5, 0.1, 0.0, rate=1.0, watchdog=FLOOR, stream_period_s=0.1)
    outcome, signals = simulate_to_outcome(paced)
    assert outcome.status == "ok"
    assert outcome.wall_time_s >= 0.5  # paced at real time
    assert len(paced.sink.streamed) >= 3  # streamed while it slept
    unpaced = _slow_setup(0.5, 0.1, 0.0, watchdog=None)
    _, expected = simulate_to_outcome(unpaced)
    np.testing.assert_array_equal(signals["x"], expected["x"])
    steps = [
        s.simulator.get_integrator().get_num_steps_taken() for s in (paced, unpaced)
    ]
    assert steps[0] == steps[1]


def test_a_sigterm_stops_a_run_paced_far_below_real_time():
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals need the main thread")
    # Paced at a millionth of real time, 1 s would take 11 days.
    setup = _slow_setup(1.0, 0.1, 0.0, rate=1.0e-6)
    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGTERM)).start()
    start = time.perf_counter()
    with sigterm_interrupts():
        outcome, _ = simulate_to_outcome(setup)
    assert outcome.status == "interrupted" and outcome.signal == "SIGTERM"
    assert time.perf_counter() - start < 10.0  # generous: it stops at once


def test_the_sink_streams_about_once_a_period_of_wall_time():
    setup = _slow_setup(0.4, 0.01, 0.005, watchdog=None, stream_period_s=0.05)
    outcome, _ = simulate_to_outcome(setup)
    assert outcome.status == "ok"
    streamed = setup.sink.streamed
    # About 0.2 s of wall time (and more on a busy machine), one a 0.05 s.
    assert 2 <= len(streamed) <= outcome.wall_time_s / 0.05 + 1
    assert np.all(np.diff(streamed) > 0)
    assert outcome.fields["samples"] == len(streamed)


@pytest.mark.parametrize(
    "dt_sim, steps, events, cause",
    [
        (0.01, 10, 5000, "events per simulated second"),
        (0.01, 100000, 10, "integrator steps of 1e-07 s"),
        (0.01, 10, 10, "slow steps"),
    ],
)
def test_the_watchdog_names_the_likely_cause(dt_sim, steps, events, cause):
    assert cause in Watchdog().cause(dt_sim, steps, events)


def test_the_watchdog_names_tiny_steps_on_a_real_run():
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.simulation.closed_loop import setup_run

    setup, _ = setup_run(load_scenario("E4", ["record=false"]))
    # A step no cable needs: E4 then goes far below the test's floor.
    setup.simulator.get_mutable_integrator().set_maximum_step_size(1.0e-6)
    setup.watchdog = Watchdog(min_real_time_factor=1000.0, window_s=1.0, min_cpu_s=0.05)
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "failed" and outcome.error is None
    assert "likely cause: integrator steps of " in outcome.failure
    assert "EA, damping" in outcome.failure and len(signals["t"]) >= 1
