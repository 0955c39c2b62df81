import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems.winches import Winches, add_cable_length_feed


def _derivatives(winches, x, u):
    context = winches.CreateDefaultContext()
    context.SetContinuousState(x)
    winches.cable_velocity_command_input.FixValue(context, u)
    return winches.EvalTimeDerivatives(context).CopyToVector()


def test_derivatives_first_order():
    winches = Winches(2, max_velocity=0.5, max_acceleration=5.0, time_constant=0.1)
    x = [2.0, 2.5, 0.1, -0.2]
    # dl/dt = l̇; dl̇/dt = (u − l̇) / T = (0.2 − 0.1) / 0.1, (−0.3 + 0.2) / 0.1.
    xdot = _derivatives(winches, x, [0.2, -0.3])
    np.testing.assert_allclose(xdot, [0.1, -0.2, 1.0, -1.0], rtol=1e-12)


def test_derivatives_ideal_integrator():
    winches = Winches(2, max_velocity=0.5, max_acceleration=5.0, time_constant=0.0)
    assert winches.CreateDefaultContext().num_continuous_states() == 2
    xdot = _derivatives(winches, [2.0, 2.5], [0.2, -0.3])
    np.testing.assert_allclose(xdot, [0.2, -0.3], rtol=1e-12)


def test_velocity_clipping():
    ideal = Winches(2, max_velocity=0.5, max_acceleration=5.0, time_constant=0.0)
    np.testing.assert_allclose(
        _derivatives(ideal, [2.0, 2.0], [1.0, -2.0]), [0.5, -0.5]
    )
    lagged = Winches(2, max_velocity=0.5, max_acceleration=5.0, time_constant=0.1)
    # The command is clipped before the loop: (0.5 − 0.4) / 0.1 = 1, not 6.
    xdot = _derivatives(lagged, [2.0, 2.0, 0.4, -0.4], [1.0, -2.0])
    np.testing.assert_allclose(xdot[2:], [1.0, -1.0], rtol=1e-12)


def test_acceleration_clipping():
    winches = Winches(3, max_velocity=0.5, max_acceleration=5.0, time_constant=0.1)
    # (0.4 − 0)/0.1 = 4 is inside ±5; (−0.5 − 0.2)/0.1 = −7 and 0.6/0.1 = 6 clip.
    xdot = _derivatives(winches, [2, 2, 2, 0.0, 0.2, -0.1], [0.4, -0.5, 0.5])
    np.testing.assert_allclose(xdot, [0.0, 0.2, -0.1, 4.0, -5.0, 5.0], rtol=1e-12)


def test_derivatives_match_a_plain_loop():
    rng = np.random.default_rng(3)
    m, v_max, a_max, T = 8, 0.5, 5.0, 0.1
    winches = Winches(m, v_max, a_max, T)
    for _ in range(20):
        x = np.concatenate([rng.uniform(1, 3, m), rng.uniform(-v_max, v_max, m)])
        u = rng.uniform(-1.0, 1.0, m)
        want = np.empty(2 * m)
        for i in range(m):
            want[i] = x[m + i]
            ui = max(-v_max, min(v_max, u[i]))
            want[m + i] = max(-a_max, min(a_max, (ui - x[m + i]) / T))
        np.testing.assert_allclose(_derivatives(winches, x, u), want, rtol=1e-12)


@pytest.mark.parametrize("T", [0.1, 0.0])
def test_derivatives_batch_is_the_systems_derivative_row_by_row(T):
    rng = np.random.default_rng(5)
    m, v_max, a_max = 8, 0.5, 5.0
    winches = Winches(m, v_max, a_max, T)
    n = 2 * m if T > 0 else m
    x = np.column_stack([rng.uniform(1, 3, (30, m)), rng.uniform(-1, 1, (30, n - m))])
    u = rng.uniform(-1.0, 1.0, (30, m))
    u[0, 0] = np.nan  # a NaN command stays NaN, as in the system
    batch = winches.derivatives_batch(x, u)
    for row, x_i, u_i in zip(batch, x, u, strict=True):
        np.testing.assert_allclose(row, _derivatives(winches, x_i, u_i), rtol=1e-12)


def test_outputs_are_state():
    winches = Winches(2, 0.5, 5.0, 0.1)
    context = winches.CreateDefaultContext()
    context.SetContinuousState([2.0, 2.5, 0.1, -0.2])
    winches.cable_velocity_command_input.FixValue(context, [0.3, 0.3])
    np.testing.assert_equal(winches.cable_length_output.Eval(context), [2.0, 2.5])
    np.testing.assert_equal(winches.cable_velocity_output.Eval(context), [0.1, -0.2])

    ideal = Winches(2, 0.5, 5.0, 0.0)
    context = ideal.CreateDefaultContext()
    context.SetContinuousState([2.0, 2.5])
    ideal.cable_velocity_command_input.FixValue(context, [0.3, -0.9])
    np.testing.assert_equal(ideal.cable_length_output.Eval(context), [2.0, 2.5])
    np.testing.assert_equal(ideal.cable_velocity_output.Eval(context), [0.3, -0.5])


def test_no_direct_feedthrough():
    winches = Winches(8, 0.5, 5.0, 0.1)
    u = winches.cable_velocity_command_input.get_index()
    for port in (winches.cable_length_output, winches.cable_velocity_output):
        assert not winches.HasDirectFeedthrough(u, port.get_index())
    # With T = 0 the velocity is the (clipped) command, so only the length
    # output can be free of feedthrough.
    ideal = Winches(8, 0.5, 5.0, 0.0)
    assert not ideal.HasDirectFeedthrough(u, ideal.cable_length_output.get_index())
    assert ideal.HasDirectFeedthrough(u, ideal.cable_velocity_output.get_index())


def test_ports_and_defaults():
    robot = load_robot()
    l0 = np.linspace(1.5, 2.2, robot.num_cables)
    winches = Winches.from_robot(robot, l0)
    assert winches.num_cables == robot.num_cables
    assert winches.time_constant == robot.winch.time_constant_s
    assert winches.get_input_port(0).get_name() == "cable_velocity_command"
    assert winches.cable_length_output.get_name() == "cable_length"
    assert winches.cable_velocity_output.get_name() == "cable_velocity"
    context = winches.CreateDefaultContext()
    np.testing.assert_equal(winches.cable_length_output.Eval(context), l0)
    np.testing.assert_equal(winches.cable_velocity_output.Eval(context), 0.0)

    context.SetContinuousState(np.ones(2 * robot.num_cables))
    winches.set_lengths(context, 2.0 * l0)
    np.testing.assert_equal(winches.cable_length_output.Eval(context), 2.0 * l0)
    np.testing.assert_equal(winches.cable_velocity_output.Eval(context), 0.0)


def _simulate_fig3(time_constant, max_acceleration=5.0, l0=2.12, u=-0.12, t=1.0):
    builder = DiagramBuilder()
    winches = builder.AddSystem(Winches(1, 0.5, max_acceleration, time_constant, [l0]))
    source = builder.AddSystem(ConstantVectorSource([u]))
    builder.Connect(source.get_output_port(), winches.cable_velocity_command_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    # Tight enough that the comparison below tests the model, not the error
    # control of the default integrator.
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    simulator.AdvanceTo(t)
    context = winches.GetMyContextFromRoot(simulator.get_context())
    return winches.cable_length_output.Eval(context)[0]


def test_fig3_ideal_winch():
    # Paper Fig. 3, right: a slack cable at 2.12 m, −0.12 m/s for 1 s → 2.00 m.
    assert _simulate_fig3(time_constant=0.0) == pytest.approx(2.0, abs=1e-9)


def test_fig3_first_order_winch():
    # l(t) = l0 + u (t − T (1 − e^(−t/T))) = 2.12 − 0.12 (0.9 + 0.1 e^−10).
    T, l0, u, t = 0.1, 2.12, -0.12, 1.0
    want = l0 + u * (t - T * (1 - math.exp(-t / T)))
    assert want == pytest.approx(2.012 - 0.012 * math.exp(-10), abs=1e-15)
    # |u| / T = 1.2 m/s² stays below the 5 m/s² limit, so no clipping here.
    assert _simulate_fig3(time_constant=T) == pytest.approx(want, abs=1e-8)


def test_fig3_acceleration_limited_winch():
    # With a_max = 0.5: l̇ = −a_max t until |u − l̇| = a_max T, i.e. l̇ = −0.07 at
    # t1 = 0.14 s; then l̇ = u + 0.05 e^(−(t − t1)/T).
    T, a_max, l0, u = 0.1, 0.5, 2.12, -0.12
    t1 = (abs(u) - a_max * T) / a_max
    want = (
        l0
        - 0.5 * a_max * t1**2
        + u * (1 - t1)
        + a_max * T * T * (1 - math.exp(-(1 - t1) / T))
    )
    got = _simulate_fig3(time_constant=T, max_acceleration=a_max)
    assert got == pytest.approx(want, abs=1e-7)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(num_cables=0), "num_cables"),
        (dict(max_velocity=0.0), "max_velocity"),
        (dict(max_acceleration=-1.0), "max_acceleration"),
        (dict(time_constant=-0.1), "time_constant"),
        (dict(time_constant=math.nan), "time_constant"),
        (dict(initial_lengths=[1.0, 2.0]), "initial_lengths"),
        (dict(initial_lengths=[1.0, 0.0, 1.0]), "initial_lengths"),
    ],
)
def test_config_errors(kwargs, field):
    args = dict(num_cables=3, max_velocity=0.5, max_acceleration=5.0, time_constant=0.1)
    args.update(kwargs)
    with pytest.raises(ConfigError, match=f"^{field}: "):
        Winches(**args)


@pytest.mark.parametrize("T", [0.1, 0.0])
def test_cable_length_feed_equals_the_length_port(T):
    """add_cable_length_feed (the C++ path the plant reads) gives exactly
    cable_length, while the winches move, for both winch models."""
    m = 3
    builder = DiagramBuilder()
    winches = builder.AddNamedSystem(
        "Winches", Winches(m, 0.5, 5.0, T, initial_lengths=[1.0, 2.0, 3.0])
    )
    command = builder.AddSystem(ConstantVectorSource([0.3, -0.2, 0.9]))
    builder.Connect(command.get_output_port(), winches.cable_velocity_command_input)
    feed = add_cable_length_feed(builder, winches)
    builder.ExportOutput(feed, "feed")
    builder.ExportOutput(winches.cable_length_output, "lengths")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.37)
    context = simulator.get_context()
    feed_value = diagram.GetOutputPort("feed").Eval(context)
    lengths = diagram.GetOutputPort("lengths").Eval(context)
    assert np.array_equal(feed_value, lengths)
    assert not np.allclose(lengths, [1.0, 2.0, 3.0])  # they did move
