"""DenseLog: a log at any rate without events. On an oscillator whose
solution is known (cos ωt) beside a discrete counter: the interpolated state
within the interpolant's error of the solution, the counter as a periodic
log event would see it, the samples at the events' instants those of a
VectorLogSink there bit for bit, and the integrator's steps untouched; a
held port that reads the continuous state is refused. On E4: a run logging
at 500 Hz meets the 25 Hz run at every common instant, bit for bit, with
the same integrator steps (heavy cables: their tensions to the catenary
solver's tolerance)."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from cdpr_drake.assembly.dense_log import DenseSpec, add_dense_log
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import setup_run
from cdpr_drake.simulation.harness import simulate_to_outcome

ROBOTS = Path(__file__).resolve().parents[2] / "cdpr_drake" / "robots"
OMEGA = 3.0
EVENT_PERIOD = 0.1


class _Oscillator(LeafSystem):
    def __init__(self):
        super().__init__()
        index = self.DeclareContinuousState(BasicVector([1.0, 0.0]))
        self.state_output = self.DeclareStateOutputPort("x", index)
        self.p_output = self.DeclareVectorOutputPort(
            "p", 1, self._p, prerequisites_of_calc={self.xc_ticket()}
        )

    def _p(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().value()[:1])

    def DoCalcTimeDerivatives(self, context, derivatives):
        p, v = context.get_continuous_state_vector().value()
        derivatives.SetFromVector([v, -(OMEGA**2) * p])


class _Counter(LeafSystem):
    def __init__(self):
        super().__init__()
        index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(EVENT_PERIOD, 0.0, self._update)
        self.count_output = self.DeclareStateOutputPort("count", index)

    def _update(self, context, discrete_state):
        discrete_state.set_value([context.get_discrete_state_vector()[0] + 1])


def _oscillator_spec(osc):
    def derivatives(rows):
        x = rows.state(osc)
        return np.column_stack([x[:, 1], -(OMEGA**2) * x[:, 0]])

    return DenseSpec(
        from_state={"p": (1, lambda rows: rows.state(osc)[:, :1])},
        derivatives={osc: (derivatives, False)},
    )


def _simulate(period, duration=2.0, dense=True):
    builder = DiagramBuilder()
    osc = builder.AddSystem(_Oscillator())
    counter = builder.AddSystem(_Counter())
    ports = {"p": osc.p_output, "count": counter.count_output}
    log = sink = None
    if dense:
        log = add_dense_log(
            builder, ports, period, _oscillator_spec(osc), grid_period=EVENT_PERIOD
        )
    sink = LogVectorOutput(counter.count_output, builder, EVENT_PERIOD)
    p_sink = LogVectorOutput(osc.p_output, builder, EVENT_PERIOD)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(0.05)
    integrator.set_target_accuracy(1e-6)
    if log is not None:
        log.attach(simulator)  # a Simulator of one's own, not the run harness
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    root = simulator.get_context()
    return (
        log.FindLog(root) if log else None,
        sink.FindLog(root),
        p_sink.FindLog(root),
        integrator.get_num_steps_taken(),
    )


def test_the_dense_log_follows_the_solution_and_the_events():
    log, counts, p_events, steps = _simulate(0.001)
    t = log.sample_times()
    p, count = log.data()
    assert len(t) == 2001 and t[-1] == 2.0
    # Cubic Hermite on steps of up to 50 ms: within a few 1e-6 of cos ωt.
    np.testing.assert_allclose(p, np.cos(OMEGA * t), atol=2e-5)
    # The counter counts the updates before t (at t = 0 none), as a periodic
    # log event at t sees it: updates at t happen after that event.
    expected = np.where(t > 0, np.ceil(t / EVENT_PERIOD - 1e-9), 0.0)
    np.testing.assert_array_equal(count, expected)
    # At the events' instants: the VectorLogSinks' values and times exactly.
    on_grid = slice(None, None, 100)
    np.testing.assert_array_equal(t[on_grid], counts.sample_times())
    np.testing.assert_array_equal(count[on_grid], counts.data()[0])
    np.testing.assert_array_equal(p[on_grid], p_events.data()[0])
    # No event of its own: the integrator takes the steps it takes without it.
    assert steps == _simulate(0.001, dense=False)[3]


def test_a_held_port_that_reads_the_continuous_state_is_refused():
    builder = DiagramBuilder()
    osc = builder.AddSystem(_Oscillator())
    spec = _oscillator_spec(osc)
    spec.from_state = {}
    log = add_dense_log(builder, {"p": osc.p_output}, 0.01, spec)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    with pytest.raises(RuntimeError, match="p depend on the continuous state"):
        log.start(simulator)


def _e4(rate=None, extra=()):
    overrides = ["duration_s=2.0", "record=false", *extra]
    if rate is not None:
        overrides.append(f"log_rate_hz={rate}")
    setup, _ = setup_run(load_scenario("E4", overrides))
    outcome, signals = simulate_to_outcome(setup)
    assert outcome.status == "ok"
    return signals, outcome.num_derivative_evaluations


def test_e4_at_500_hz_meets_the_25_hz_log_at_every_common_instant():
    coarse, evaluations = _e4()
    fine, fine_evaluations = _e4(500)
    assert fine_evaluations == evaluations
    n = len(coarse["t"])
    assert len(fine["t"]) == 20 * (n - 1) + 1
    for name, v in coarse.items():
        if np.ndim(v) and len(v) == n:
            np.testing.assert_array_equal(fine[name][::20], v, err_msg=name)
        else:
            np.testing.assert_array_equal(fine[name], v, err_msg=name)


def test_a_plain_simulator_feeds_the_loggers_once_attached():
    from pydrake.systems.analysis import ApplySimulatorConfig

    from cdpr_drake.assembly.closed_loop import make_diagram, settled_context
    from cdpr_drake.assembly.parts import attach_loggers

    overrides = ["duration_s=0.4", "record=false", "log_rate_hz=500"]
    scenario = load_scenario("E4", overrides)
    diagram, h = make_diagram(scenario)
    simulator = Simulator(diagram, settled_context(diagram, h))
    ApplySimulatorConfig(scenario.simulator, simulator)
    attach_loggers(h.loggers, simulator)
    simulator.AdvanceTo(scenario.duration_s)
    log = h.loggers["tension_true"].FindLog(simulator.get_context())
    assert log.num_samples() == 201 and log.data().shape == (8, 201)
    np.testing.assert_array_equal(
        log.data()[:, -1],
        diagram.GetOutputPort("tension_true").Eval(simulator.get_context()),
    )


def test_heavy_cables_meet_at_the_common_instants_to_newtons_tolerance(tmp_path):
    # The tensions come from a copy of the plant, whose catenary solves start
    # from its own last solutions: equal to the solver's tolerance, not bit
    # for bit; everything else is.
    robot = Path(ROBOTS, "acrobot.yaml").read_text()
    path = tmp_path / "heavy.yaml"
    path.write_text(robot + "\ncable_mass_per_length_kg_per_m: [0.0025]\n")
    extra = [f"robot={path}", "duration_s=1.0"]
    coarse, evaluations = _e4(extra=extra)
    fine, fine_evaluations = _e4(500, extra=extra)
    assert fine_evaluations == evaluations
    for name in ("tension_true", "tension_winch"):
        np.testing.assert_allclose(fine[name][::20], coarse[name], rtol=0, atol=1e-6)
    for name in ("p_WP", "cable_length", "tension_measured", "features"):
        np.testing.assert_array_equal(fine[name][::20], coarse[name], err_msg=name)
