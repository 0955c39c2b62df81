"""The compiled core (cdpr_drake.systems.cable_core) against the Python
reference it replaces: CablePlant._dynamics and the scalar Python of
Winches.DoCalcTimeDerivatives, on random states, at the system level and
over a whole simulation; and the fallback to Python.

Without the extension (installed with no C compiler) the comparisons skip,
except under CI=true, where the extension must have been built."""

import dataclasses
import math
import os
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from cdpr_drake.assembly.plant_demo import (
    DURATION_S,
    default_simulator_config,
    initial_pose,
    scripted_length_profile,
)
from cdpr_drake.model.kinematics import cable_lengths
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems import plant as plant_module
from cdpr_drake.systems.plant import (
    NUM_STATES,
    PARAMS_HEADER,
    PURE_PYTHON_ENV,
    CablePlant,
    compiled_core,
    make_state,
    pack_robot,
)
from cdpr_drake.systems.winches import Winches

try:
    from cdpr_drake.systems import cable_core as _cable_core
except ImportError:
    _cable_core = None
    if os.environ.get("CI") == "true":
        raise

needs_core = pytest.mark.skipif(
    _cable_core is None, reason="cdpr_drake.systems.cable_core was not built"
)

ACROBOT = load_robot()
# The acrobot's CoM is at P's origin and its inertia diagonal: a variant with
# an offset CoM and a full inertia exercises every term of Newton-Euler.
_I = np.array([[0.02, 0.003, -0.002], [0.003, 0.03, 0.004], [-0.002, 0.004, 0.04]])
SKEWED = dataclasses.replace(
    ACROBOT,
    p_PScm=np.array([0.01, -0.02, 0.015]),
    I_Scm_P=_I,
    damping=ACROBOT.damping * np.linspace(0.5, 3.0, ACROBOT.num_cables),
)


@pytest.fixture(autouse=True)
def _compiled_unless_asked(monkeypatch):
    """Each test starts with the compiled core allowed, whatever the
    environment the suite runs in says."""
    monkeypatch.delenv(PURE_PYTHON_ENV, raising=False)


def _python_plant(monkeypatch, robot):
    with monkeypatch.context() as m:
        m.setenv(PURE_PYTHON_ENV, "1")
        plant = CablePlant(robot)
    assert plant.core == "python"
    return plant


def _assert_close(compiled, python):
    """≤ 1e-12 relative, with the vector's largest entry as the scale of
    entries that cancel to near zero."""
    compiled, python = np.asarray(compiled), np.asarray(python)
    scale = max(1.0, float(np.max(np.abs(python), initial=0.0)))
    np.testing.assert_allclose(compiled, python, rtol=1e-12, atol=1e-12 * scale)


def _core_outputs(plant, x, l):
    xdot = np.full(NUM_STATES, np.nan)
    tension = np.full(plant._m, np.nan)
    _cable_core.plant(
        plant._params, np.asarray(x, float), np.asarray(l, float), xdot, tension
    )
    return xdot, tension


def _random_case(rng, robot):
    """A state with a non-unit quaternion and lengths mixing slack, taut and
    barely taut cables (stretch of µm, where damping decides)."""
    X = RigidTransform(
        RollPitchYaw(rng.uniform(-0.6, 0.6, 3)),
        [*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.1, 0.8)],
    )
    x = make_state(X, rng.uniform(-2, 2, 6))
    x[0:4] *= rng.uniform(0.5, 2.0)  # the plant normalises it
    d = cable_lengths(robot, X)
    kind = rng.integers(0, 3, robot.num_cables)
    dl = np.where(
        kind == 0,
        rng.uniform(0.0, 0.05, robot.num_cables),  # slack
        np.where(
            kind == 1,
            -rng.uniform(1e-4, 0.02, robot.num_cables),  # taut
            -rng.uniform(0.0, 2e-5, robot.num_cables),  # damping may push
        ),
    )
    return x, d + dl


# --- the plant ---------------------------------------------------------------


def test_core_attribute_and_forced_python(monkeypatch):
    expected = "python" if _cable_core is None else "compiled"
    assert CablePlant(ACROBOT).core == expected
    assert Winches.from_robot(ACROBOT).core == expected
    monkeypatch.setenv(PURE_PYTHON_ENV, "1")
    assert CablePlant(ACROBOT).core == "python"
    assert Winches.from_robot(ACROBOT).core == "python"
    assert compiled_core() is None
    monkeypatch.setenv(PURE_PYTHON_ENV, "0")
    assert CablePlant(ACROBOT).core == expected


def test_forced_python_is_read_at_construction(monkeypatch):
    plant = CablePlant(ACROBOT)
    monkeypatch.setenv(PURE_PYTHON_ENV, "1")
    assert plant.core == ("python" if _cable_core is None else "compiled")


def test_missing_or_stale_extension_falls_back_to_python(monkeypatch):
    with monkeypatch.context() as m:
        m.setitem(sys.modules, "cdpr_drake.systems.cable_core", None)  # ImportError
        assert compiled_core() is None
        assert CablePlant(ACROBOT).core == "python"
        assert Winches.from_robot(ACROBOT).core == "python"
    if _cable_core is not None:
        monkeypatch.setattr(_cable_core, "VERSION", plant_module.CORE_VERSION + 1)
        assert compiled_core() is None
        assert CablePlant(ACROBOT).core == "python"


def test_pack_robot_layout():
    p = pack_robot(SKEWED)
    m = SKEWED.num_cables
    assert p.dtype == np.float64 and p.size == PARAMS_HEADER + 8 * m
    assert p[0] == m and p[1] == SKEWED.mass
    np.testing.assert_array_equal(p[2:5], SKEWED.p_PScm)
    np.testing.assert_array_equal(p[5:14], SKEWED.I_Scm_P.ravel())
    np.testing.assert_array_equal(p[14:23], np.linalg.inv(SKEWED.I_Scm_P).ravel())
    cables = p[PARAMS_HEADER:].reshape(m, 8)
    np.testing.assert_array_equal(cables[:, 0:3], SKEWED.p_WA)
    np.testing.assert_array_equal(cables[:, 3:6], SKEWED.p_PB)
    np.testing.assert_array_equal(cables[:, 6], SKEWED.EA)
    np.testing.assert_array_equal(cables[:, 7], SKEWED.damping)


@needs_core
@pytest.mark.parametrize("robot", [ACROBOT, SKEWED], ids=["acrobot", "skewed"])
def test_plant_core_matches_python_on_random_states(robot):
    """500 states; every kind of cable is met many times over."""
    plant = CablePlant(robot)
    rng = np.random.default_rng(6)
    seen = {"slack": 0, "taut": 0, "damping would push": 0}
    for _ in range(500):
        x, l = _random_case(rng, robot)
        xdot, tension = _core_outputs(plant, x, l)
        _assert_close(xdot, plant._dynamics(x.tolist(), l.tolist()))
        expected = plant._dynamics(x.tolist(), l.tolist(), want_derivatives=False)
        _assert_close(tension, expected)
        d = cable_lengths(robot, pose_of(x))
        seen["slack"] += int(np.sum(d <= l))
        seen["taut"] += int(np.sum(np.asarray(expected) > 0))
        seen["damping would push"] += int(
            np.sum((d > l) & (np.asarray(expected) == 0.0))
        )
    assert min(seen.values()) > 100, seen


def pose_of(x):
    return plant_module.pose_from_state(x)


@needs_core
@settings(max_examples=200, deadline=None)
@given(
    q=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: math.hypot(*q) > 0.1
    ),
    p=st.tuples(*[st.floats(-0.3, 0.3)] * 2, st.floats(0.1, 0.8)),
    V=st.lists(st.floats(-3, 3), min_size=6, max_size=6),
    dl=st.lists(
        st.one_of(st.floats(-0.05, 0.05), st.floats(-3e-5, 0.0)),
        min_size=8,
        max_size=8,
    ),
)
def test_plant_core_matches_python_hypothesis(q, p, V, dl):
    plant = CablePlant(SKEWED)
    x = np.array([*q, *p, *V], dtype=float)  # a quaternion of any norm
    l = cable_lengths(SKEWED, pose_of(x)) + np.asarray(dl)
    xdot, tension = _core_outputs(plant, x, l)
    _assert_close(xdot, plant._dynamics(x.tolist(), l.tolist()))
    _assert_close(tension, plant._dynamics(x.tolist(), l.tolist(), False))
    _assert_close(tension, plant.cable_tensions(x, l))
    assert np.all(tension >= 0.0)


@needs_core
def test_plant_systems_agree_on_derivatives_and_tensions(monkeypatch):
    compiled = CablePlant(SKEWED)
    python = _python_plant(monkeypatch, SKEWED)
    assert compiled.core == "compiled"
    rng = np.random.default_rng(7)
    contexts = [compiled.CreateDefaultContext(), python.CreateDefaultContext()]
    for _ in range(50):
        x, l = _random_case(rng, SKEWED)
        for system, context in zip([compiled, python], contexts, strict=True):
            context.SetContinuousState(x)
            system.cable_length_input.FixValue(context, l)
        a, b = (
            s.EvalTimeDerivatives(c).CopyToVector()
            for s, c in zip([compiled, python], contexts, strict=True)
        )
        _assert_close(a, b)
        _assert_close(
            compiled.tension_output.Eval(contexts[0]),
            python.tension_output.Eval(contexts[1]),
        )
        assert compiled.cable_tensions(x.tolist(), l.tolist()) == pytest.approx(
            python.cable_tensions(x.tolist(), l.tolist()), rel=1e-12, abs=1e-9
        )


@needs_core
def test_plant_core_rejects_bad_buffers():
    plant = CablePlant(ACROBOT)
    x, l = make_state(initial_pose()), np.ones(ACROBOT.num_cables)
    out, tension = np.zeros(NUM_STATES), np.zeros(ACROBOT.num_cables)
    core, params = _cable_core.plant, plant._params
    with pytest.raises(ValueError, match="x"):
        core(params, x[:12], l, out, tension)
    with pytest.raises(ValueError, match="l"):
        core(params, x, l[:7], out, tension)
    with pytest.raises(TypeError, match="float64"):
        core(params, x, l.astype(np.float32), out, tension)
    with pytest.raises(ValueError, match="params"):
        core(np.zeros(5), x, l, out, tension)
    read_only = np.zeros(NUM_STATES)
    read_only.flags.writeable = False
    with pytest.raises((ValueError, BufferError)):
        core(params, x, l, read_only, None)
    with pytest.raises(TypeError):
        core(params, x, l, out)
    core(params, x, l, None, None)  # nothing asked, nothing done


# --- the winches -------------------------------------------------------------


def _winch_pair(monkeypatch, T, v_max=0.5, a_max=5.0, m=8):
    compiled = Winches(m, v_max, a_max, T)
    with monkeypatch.context() as mp:
        mp.setenv(PURE_PYTHON_ENV, "1")
        python = Winches(m, v_max, a_max, T)
    assert (compiled.core, python.core) == ("compiled", "python")
    return compiled, python


def _winch_derivatives(winches, x, u):
    context = winches.CreateDefaultContext()
    context.SetContinuousState(x)
    winches.cable_velocity_command_input.FixValue(context, u)
    return winches.EvalTimeDerivatives(context).CopyToVector()


@needs_core
@pytest.mark.parametrize("T", [0.1, 0.0])
@pytest.mark.parametrize("limits", [(0.5, 5.0), (math.inf, math.inf)])
def test_winch_core_matches_python(monkeypatch, T, limits):
    m = 8
    compiled, python = _winch_pair(monkeypatch, T, *limits, m=m)
    rng = np.random.default_rng(8)
    n = 2 * m if T > 0 else m
    for _ in range(200):
        x = np.concatenate([rng.uniform(1, 3, m), rng.uniform(-1, 1, m)])[:n]
        u = rng.uniform(-1.0, 1.0, m)
        u[rng.random(m) < 0.1] = np.nan  # a NaN command stays NaN
        a = _winch_derivatives(compiled, x, u)
        b = _winch_derivatives(python, x, u)
        np.testing.assert_array_equal(a, b)  # same operations, same bits


@needs_core
def test_winch_core_clips_velocity_and_acceleration_and_keeps_nan(monkeypatch):
    compiled, python = _winch_pair(monkeypatch, 0.1, m=6)
    x = [2.0] * 6 + [0.0, 0.2, -0.1, 0.4, 0.0, 0.0]
    u = [0.4, -0.5, 0.5, 1.0, np.nan, -np.inf]
    expected = [0.0, 0.2, -0.1, 0.4, 0.0, 0.0, 4.0, -5.0, 5.0, 1.0, np.nan, -5.0]
    for winches in (compiled, python):
        # (0.5 − 0.4) / 0.1 is 1 less an ulp: close, and NaN where NaN.
        np.testing.assert_allclose(
            _winch_derivatives(winches, x, u), expected, rtol=1e-15, atol=0
        )
    compiled, python = _winch_pair(monkeypatch, 0.0, m=4)
    for winches in (compiled, python):
        np.testing.assert_array_equal(
            _winch_derivatives(winches, [2.0] * 4, [1.0, -2.0, np.nan, 0.25]),
            [0.5, -0.5, np.nan, 0.25],
        )


@needs_core
def test_winch_core_rejects_bad_buffers():
    core = _cable_core.winches
    u, x, out = np.zeros(4), np.zeros(8), np.zeros(8)
    core(u, x, out, 0.5, 5.0, 0.1)
    core(u, None, out[:4], 0.5, 5.0, 0.0)
    with pytest.raises(ValueError, match="x"):
        core(u, x[:7], out, 0.5, 5.0, 0.1)
    with pytest.raises(ValueError, match="xdot"):
        core(u, x, out[:4], 0.5, 5.0, 0.1)
    with pytest.raises(TypeError):
        core(u, x, out, "fast", 5.0, 0.1)


# --- a whole simulation --------------------------------------------------------


def _simulate_demo(robot):
    """The scripted profile as winch commands → Winches → CablePlant, 8 s with
    the demo's error-controlled RK3; returns (plant core, final plant state,
    final winch state, derivative evaluations)."""
    profile = scripted_length_profile(robot)
    builder = DiagramBuilder()
    command = builder.AddSystem(TrajectorySource(profile.trajectory().derivative()))
    winches = builder.AddSystem(Winches.from_robot(robot, initial_lengths=profile.l[0]))
    plant = builder.AddSystem(CablePlant(robot))
    builder.Connect(command.get_output_port(), winches.cable_velocity_command_input)
    builder.Connect(winches.cable_length_output, plant.cable_length_input)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(default_simulator_config(), simulator)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)
    plant.set_state(plant.GetMyMutableContextFromRoot(root), initial_pose())
    simulator.AdvanceTo(DURATION_S)
    return (
        (plant.core, winches.core),
        plant_context.get_continuous_state_vector().CopyToVector(),
        winches.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector(),
        simulator.get_integrator().get_num_derivative_evaluations(),
    )


@needs_core
def test_simulation_gives_the_same_trajectory_with_both_cores(monkeypatch):
    cores, x, w, n = _simulate_demo(ACROBOT)
    monkeypatch.setenv(PURE_PYTHON_ENV, "1")
    cores_py, x_py, w_py, n_py = _simulate_demo(ACROBOT)
    assert cores == ("compiled", "compiled")
    assert cores_py == ("python", "python")
    assert n == n_py  # the same steps were taken
    np.testing.assert_allclose(x, x_py, rtol=0, atol=1e-9)
    np.testing.assert_allclose(w, w_py, rtol=0, atol=1e-9)
    assert np.linalg.norm(x[4:7] - initial_pose().translation()) > 0.01  # it moved


def test_bench_floor_reports_the_cores_and_the_io_only_reference():
    from analysis.bench import floor

    f = floor(repeat=1)
    expected = "python" if _cable_core is None else "compiled"
    assert f["plant_core"] == f["winches_core"] == expected
    assert PURE_PYTHON_ENV not in os.environ  # restored after the Python figures
    assert f["io_only_inputs"] == ACROBOT.num_cables
    assert f["winches_states"] == 2 * ACROBOT.num_cables
    for key in [
        "io_only_in_simulator_us",
        "python_plant_in_simulator_us",
        "winches_in_simulator_us",
        "python_winches_in_simulator_us",
        "winches_io_only_in_simulator_us",
    ]:
        assert f[key] > 0, key
    assert np.isclose(
        f["io_only_ratio"], f["io_only_in_simulator_us"] / f["empty_in_simulator_us"]
    )
