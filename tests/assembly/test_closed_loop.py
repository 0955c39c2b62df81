"""Fig. 4 into a caller's builder: its blocks and exported signals, a logger
on any port, a law of the caller's in the VS law's place, and the settled
start that lets a plain Simulator run it as `simulate` does."""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from cdpr_drake.assembly.closed_loop import (
    FIG4_BLOCKS,
    LOGGED_SIGNALS,
    SIGNALS,
    add_closed_loop,
    make_diagram,
    set_settled_state,
    settled_context,
    settled_state,
)
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import simulate
from cdpr_drake.simulation.harness import advance


@pytest.fixture(scope="module")
def e4():
    return load_scenario("E4", ["duration_s=1.0", "record=false"])


def test_make_diagram_exports_every_signal_by_name(e4):
    diagram, h = make_diagram(e4)
    exported = {
        diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())
    }
    # The TDA's tensions, the winch-end tensions of heavy cables and the room's
    # interference exist only with the TDA or a robot as built.
    assert exported == set(SIGNALS) - {
        "tension_desired",
        "tension_winch",
        "interference",
    }
    assert set(h.ports) == exported
    assert set(FIG4_BLOCKS) <= {s.get_name() for s in diagram.GetSystems()}
    assert diagram.num_input_ports() == 0  # a closed loop
    assert list(h.loggers) == [k for k in LOGGED_SIGNALS if k in h.ports]
    # The exports are the systems' own ports.
    context = diagram.CreateDefaultContext()
    np.testing.assert_array_equal(
        diagram.GetOutputPort("cable_length").Eval(context),
        h.initial_lengths,
    )


def test_the_tda_diagram_exports_its_desired_tensions():
    diagram, h = make_diagram(load_scenario("E4", ["tension_management=tda"]))
    assert h.tca is None and h.tda is not None
    assert diagram.HasOutputPort("tension_desired")
    assert "tension_desired" in h.loggers


def test_a_default_context_starts_at_the_origin_a_settled_one_at_rest(e4):
    diagram, h = make_diagram(e4)
    default = h.plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    np.testing.assert_array_equal(
        default.get_continuous_state_vector().CopyToVector()[4:7], 0.0
    )
    root = settled_context(diagram, h)
    x = h.plant.GetMyContextFromRoot(root).get_continuous_state_vector()
    x0 = settled_state(e4, h.models.true_robot, h.initial_lengths)
    np.testing.assert_array_equal(x.CopyToVector(), x0)
    assert np.all(x0[7:] == 0.0)  # at rest
    np.testing.assert_allclose(
        x0[4:7], e4.initial_pose.to_rigid_transform().translation(), atol=5e-3
    )


def test_a_plain_simulator_from_the_settled_context_is_simulate(e4):
    """Bit for bit, with the integrator stopped where the harness stops it
    (the ends of its slices of simulated time)."""
    signals, _, _ = simulate(e4)
    diagram, h = make_diagram(e4)
    simulator = Simulator(diagram, settled_context(diagram, h))
    ApplySimulatorConfig(e4.simulator, simulator)
    simulator.Initialize()
    advance(simulator, e4.duration_s)
    context = simulator.get_context()
    n = len(signals["t"])
    for name in ("cable_length", "tension_true", "features", "p_WP_hat"):
        log = h.loggers[name].FindLog(context).data().T
        np.testing.assert_array_equal(log[:n], signals[name], err_msg=name)
    state = h.loggers["state"].FindLog(context).data().T
    np.testing.assert_array_equal(state[:n, 4:7], signals["p_WP"])


def test_add_closed_loop_into_a_users_builder_and_log_any_port(e4):
    builder = DiagramBuilder()
    h = add_closed_loop(builder, e4)
    # The issue's own example: a logger on the VS law's twist.
    twist = LogVectorOutput(h.law.V_C_C_output, builder, e4.control_period)
    error = LogVectorOutput(h.ports["cable_velocity_vs"], builder, 0.1)
    diagram = builder.Build()
    assert diagram.num_output_ports() == 0  # exporting is make_diagram's
    simulator = Simulator(diagram, settled_context(diagram, h))
    ApplySimulatorConfig(e4.simulator, simulator)
    simulator.AdvanceTo(0.2)
    context = simulator.get_context()
    V = twist.FindLog(context).data()
    assert V.shape[0] == 6 and np.linalg.norm(V[:, -1]) > 0
    assert error.FindLog(context).data().shape[1] == 3


class HoldStill(LeafSystem):
    """A caller's law: commands no twist, whatever it sees."""

    def __init__(self):
        super().__init__()
        self.features_input = self.DeclareVectorInputPort("features", 6)
        self.V_C_C_output = self.DeclareVectorOutputPort(
            "V_C_C", 6, lambda context, output: output.SetZero()
        )


def test_a_callers_law_in_the_place_of_the_visual_servo_law(e4):
    diagram, h = make_diagram(e4, law=HoldStill())
    assert isinstance(h.law, HoldStill)
    assert h.law.get_name() == "VisualServoLaw"  # its place in Fig. 4
    names = {s.get_name() for s in diagram.GetSystems()}
    assert set(FIG4_BLOCKS) <= names
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    x0 = set_settled_state(h, root)
    ApplySimulatorConfig(e4.simulator, simulator)
    simulator.AdvanceTo(0.5)
    vs = h.loggers["cable_velocity_vs"].FindLog(simulator.get_context()).data()
    assert np.all(vs == 0.0)
    # Only the TCA moves the winches: the platform stays within 2 cm.
    p = diagram.GetOutputPort("X_WP").Eval(simulator.get_context()).translation()
    assert np.linalg.norm(p - x0[4:7]) < 0.02
