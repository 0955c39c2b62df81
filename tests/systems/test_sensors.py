import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems.sensors import TensionSensors

PERIOD = 1 / 25


def _sensors(m=8, seed=0, ideal=False, accuracy_N=0.24, repeatability_N=0.01):
    return TensionSensors(
        m, PERIOD, -25.0, 75.0, accuracy_N, repeatability_N, seed, ideal
    )


def _samples(sensors, tau, n, context=None):
    """n successive periodic samples with tension_true fixed at tau."""
    if context is None:
        context = sensors.CreateDefaultContext()
    sensors.tension_true_input.FixValue(context, tau)
    out = np.empty((n, sensors.num_cables))
    for k in range(n):
        context.SetDiscreteState(sensors.EvalUniquePeriodicDiscreteUpdate(context))
        out[k] = sensors.tension_measured_output.Eval(context)
    return out


def test_range_clipping():
    sensors = _sensors(m=6)
    tau = [-1000.0, -25.5, -30.0, 75.5, 80.0, 1e6]
    # Bias (0.24 N std) and noise cannot bring these back into range.
    np.testing.assert_equal(
        _samples(sensors, tau, 3), [[-25, -25, -25, 75, 75, 75]] * 3
    )


def test_ideal_equals_input():
    sensors = _sensors(m=4, ideal=True)
    np.testing.assert_equal(sensors.bias, 0.0)
    tau = [-24.0, 0.0, 3.25, 74.9]
    np.testing.assert_equal(_samples(sensors, tau, 1)[0], tau)
    # The range is the sensor's, so an ideal sensor still clips.
    np.testing.assert_equal(_samples(sensors, [-30, 0, 1, 90], 1)[0], [-25, 0, 1, 75])


def test_noise_statistics():
    n, tau = 2000, 10.0
    sensors = _sensors(m=8, seed=4)
    samples = _samples(sensors, np.full(8, tau), n)
    error = samples - tau
    # Sample std of n normal draws has a relative std of about 1/sqrt(2n) ≈ 1.6%.
    np.testing.assert_allclose(error.std(axis=0, ddof=1), 0.01, rtol=0.08)
    # The bias is constant: each half's mean is the bias to within the noise
    # (std 0.01/sqrt(1000) ≈ 3e-4 N).
    for half in (error[: n // 2], error[n // 2 :]):
        np.testing.assert_allclose(half.mean(axis=0), sensors.bias, atol=1.5e-3)
    # Noise of different sensors and samples is uncorrelated.
    noise = error - sensors.bias
    corr = np.corrcoef(noise.T)
    assert np.max(np.abs(corr - np.eye(8))) < 0.1
    lag1 = np.mean(noise[1:] * noise[:-1]) / np.mean(noise**2)
    assert abs(lag1) < 0.1


def test_bias_statistics():
    # Many sensors, so the spread of their biases estimates accuracy_N.
    sensors = _sensors(m=4000, seed=5)
    assert sensors.bias.std(ddof=1) == pytest.approx(0.24, rel=0.05)
    assert abs(sensors.bias.mean()) < 4 * 0.24 / math.sqrt(4000)


def test_same_seed_same_samples():
    tau = np.linspace(1.0, 8.0, 8)
    first = _sensors(seed=7)
    want = _samples(first, tau, 5)
    # Another system with the same seed, with contexts made before and in
    # between, gives the same bias and samples.
    second = _sensors(seed=7)
    for _ in range(3):
        second.CreateDefaultContext()
    np.testing.assert_equal(second.bias, first.bias)
    np.testing.assert_equal(_samples(second, tau, 5), want)
    np.testing.assert_equal(_samples(first, tau, 5), want)
    # A context cloned mid-way replays the same continuation.
    context = first.CreateDefaultContext()
    _samples(first, tau, 2, context)
    clone = context.Clone()
    np.testing.assert_equal(_samples(first, tau, 3, context), want[2:])
    np.testing.assert_equal(_samples(first, tau, 3, clone), want[2:])


def test_different_seeds_differ():
    tau = np.full(8, 5.0)
    a, b = _sensors(seed=1), _sensors(seed=2)
    assert np.all(a.bias != b.bias)
    noise_a = _samples(a, tau, 3) - a.bias
    noise_b = _samples(b, tau, 3) - b.bias
    assert np.all(noise_a != noise_b)
    # Successive samples of one seed differ too.
    assert np.all(noise_a[0] != noise_a[1])


def test_sample_and_hold():
    # Ideal sensors on a ramp τ(t) = 10 t N: the output is τ at the last sample.
    builder = DiagramBuilder()
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], [[0.0, 10.0]])
    source = builder.AddSystem(TrajectorySource(ramp))
    sensors = builder.AddSystem(
        TensionSensors(1, PERIOD, -25.0, 75.0, 0.24, 0.01, seed=0, ideal=True)
    )
    builder.Connect(source.get_output_port(), sensors.tension_true_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = sensors.GetMyContextFromRoot(simulator.get_mutable_context())
    simulator.Initialize()
    # Sampled at initialization, so measured from t = 0, not zeros.
    assert sensors.tension_measured_output.Eval(context)[0] == 0.0
    # Mid-period times, away from the sample instants k * PERIOD.
    for t, last_sample in [
        (0.01, 0.0),
        (0.039, 0.0),
        (0.041, 0.04),
        (0.079, 0.04),
        (0.1, 0.08),
        (0.5, 0.48),
    ]:
        simulator.AdvanceTo(t)
        got = sensors.tension_measured_output.Eval(context)[0]
        assert got == pytest.approx(10.0 * last_sample, abs=1e-12), t


def test_no_direct_feedthrough():
    sensors = _sensors()
    assert not sensors.HasDirectFeedthrough(
        sensors.tension_true_input.get_index(),
        sensors.tension_measured_output.get_index(),
    )


def test_from_robot():
    robot = load_robot()
    sensors = TensionSensors.from_robot(robot, PERIOD, seed=3)
    assert sensors.num_cables == robot.num_cables
    assert sensors.period == PERIOD
    assert sensors.get_input_port(0).get_name() == "tension_true"
    assert sensors.tension_measured_output.get_name() == "tension_measured"
    s = robot.tension_sensor
    same = TensionSensors(
        8, PERIOD, s.min_N, s.max_N, s.accuracy_N, s.repeatability_N, 3
    )
    np.testing.assert_equal(sensors.bias, same.bias)
    tau = np.linspace(0.0, 70.0, 8)
    np.testing.assert_equal(_samples(sensors, tau, 3), _samples(same, tau, 3))
    assert np.all(TensionSensors.from_robot(robot, PERIOD, 3, ideal=True).bias == 0)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(num_cables=0), "num_cables"),
        (dict(period=0.0), "period"),
        (dict(period=-0.04), "period"),
        (dict(period=math.inf), "period"),
        (dict(min_N=75.0), "max_N"),
        (dict(accuracy_N=-0.1), "accuracy_N"),
        (dict(repeatability_N=math.nan), "repeatability_N"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
    ],
)
def test_config_errors(kwargs, field):
    args = dict(
        num_cables=8,
        period=PERIOD,
        min_N=-25.0,
        max_N=75.0,
        accuracy_N=0.24,
        repeatability_N=0.01,
    )
    args.update(kwargs)
    with pytest.raises(ConfigError, match=f"^{field}: "):
        TensionSensors(**args)
