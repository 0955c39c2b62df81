"""CablePlant's robot-as-built law (pulleys, heavy cables, the drums'
calibration): alone on its context with fixed lengths, its compiled core
against its Python reference, the paper's law at r = 0, energy at fixed
lengths, and a platform hanging at rest on sagging cables in balance, its
cable forces checked by lumped-mass chains."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from cdpr_drake.model.cables import (
    end_forces,
    exit_points,
    lengths_for_tensions,
    net_wrench,
)
from cdpr_drake.model.catenary import solve_span
from cdpr_drake.model.kinematics import (
    pretensioned_lengths,
    static_tensions,
)
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems.plant import (
    CablePlant,
    compiled_core,
    make_state,
    pose_from_state,
)

ACROBOT = load_robot()
X0_ACROBOT = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])
# ACROBOT as built (the values of the README's run): 15 mm swivel pulleys
# entered upwards, 2.5 g/m rope.
BUILT = ACROBOT.with_changes(
    pulley_radius_m=[0.015],
    pulley_axis_W=[[0.0, 0.0, 1.0]],
    cable_mass_per_length_kg_per_m=[0.0025],
    drum_scale=[1.002],
    length_offset_m=[0.0],
)
COGIRO = load_robot("cogiro")
X0_COGIRO = pose_from_xyz_rxyz_deg(
    COGIRO.initial_pose.xyz, COGIRO.initial_pose.rxyz_deg
)
# A heavy-rope CoGiRo: 10 cm pulleys, 8 mm steel-core rope at 0.25 kg/m.
HEAVY = COGIRO.with_changes(
    pulley_radius_m=[0.1],
    pulley_axis_W=[[0.0, 0.0, 1.0]],
    cable_mass_per_length_kg_per_m=[0.25],
)


def _test_chain():
    """tests/model/test_catenary.py's lumped-mass chain."""
    path = Path(__file__).parents[1] / "model" / "test_catenary.py"
    spec = importlib.util.spec_from_file_location("test_catenary_chain", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.lumped_chain


def _homed_counts(robot, X_WP, tau_min=1.0):
    """The winches' counts that hold the robot as built at X_WP with the
    paper's model's tensions (drum_scale · count + offset = l_true)."""
    tau = static_tensions(robot.nominal(), X_WP, tau_min=tau_min)
    l_true = lengths_for_tensions(robot, X_WP, tau)
    return (l_true - robot.length_offset) / robot.drum_scale, tau


def test_outputs_on_its_own_context_with_fixed_lengths():
    plant = CablePlant(BUILT)
    assert plant.real
    context = plant.CreateDefaultContext()
    counts, tau = _homed_counts(BUILT, X0_ACROBOT)
    plant.set_state(context, X0_ACROBOT)
    plant.cable_length_input.FixValue(context, counts)
    at_B = plant.tension_output.Eval(context)
    at_winch = plant.tension_winch_output.Eval(context)
    sensed = plant.tension_sensed_output.Eval(context)
    # Homed: the tensions the lengths were made for, at B_i.
    np.testing.assert_allclose(at_B, tau, rtol=1e-9)
    # The winch's end carries the cable's weight above B: w (z_C − z_B).
    p_WC, _ = exit_points(BUILT, X0_ACROBOT)
    p_WB = X0_ACROBOT.translation() + BUILT.p_PB @ X0_ACROBOT.rotation().matrix().T
    w = 0.0025 * 9.81
    np.testing.assert_allclose(
        at_winch - at_B, w * (p_WC[:, 2] - p_WB[:, 2]), rtol=2e-3
    )
    np.testing.assert_array_equal(sensed, at_B)  # sensors near B_i by default
    winch_sensors = BUILT.with_changes(
        tension_sensor=BUILT.tension_sensor.__class__(location="winch")
    )
    plant_w = CablePlant(winch_sensors)
    context_w = plant_w.CreateDefaultContext()
    plant_w.set_state(context_w, X0_ACROBOT)
    plant_w.cable_length_input.FixValue(context_w, counts)
    np.testing.assert_allclose(plant_w.tension_sensed_output.Eval(context_w), at_winch)
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    assert np.all(np.isfinite(derivatives.CopyToVector()))


def test_paper_law_at_zero_radius_and_no_mass():
    """as_built=True on ACROBOT's file (point pulleys, massless cables, drums
    exact) gives the paper's law's derivative and tensions to rounding."""
    ideal, built = CablePlant(ACROBOT), CablePlant(ACROBOT, as_built=True)
    assert not ideal.real and built.real
    l, _ = pretensioned_lengths(ACROBOT, X0_ACROBOT, tau_min=1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = make_state(X0_ACROBOT, rng.normal(0, 0.2, 6))
        x[4:7] += rng.normal(0, 0.003, 3)
        a = np.array(ideal._dynamics(x.tolist(), l.tolist()))
        b = np.array(built._dynamics_real(x.tolist(), l.tolist()))
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            built.real_tensions(x, l)[0], ideal.cable_tensions(x, l), atol=1e-10
        )
    with pytest.raises(ValueError, match="as_built=False"):
        CablePlant(BUILT, as_built=False)


def test_drum_calibration_scales_and_offsets_the_lengths():
    """drum_scale s and length_offset o at counts l are the exact drums at
    s l + o."""
    s, o = np.linspace(0.99, 1.01, 8), np.linspace(-0.002, 0.003, 8)
    calibrated = BUILT.with_changes(drum_scale=s.tolist(), length_offset_m=o.tolist())
    exact = BUILT.with_changes(drum_scale=[1.0], length_offset_m=[0.0])
    counts, _ = _homed_counts(exact, X0_ACROBOT)
    x = make_state(X0_ACROBOT, [0.1, 0.0, -0.1, 0.01, 0.02, 0.0])
    a = CablePlant(calibrated)._dynamics_real(x.tolist(), counts.tolist())
    b = CablePlant(exact)._dynamics_real(x.tolist(), (s * counts + o).tolist())
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(
    compiled_core() is None or not hasattr(compiled_core(), "plant_real"),
    reason="the compiled core is not built",
)
def test_compiled_core_repeats_the_python_reference():
    for robot, X0 in ((BUILT, X0_ACROBOT), (HEAVY, X0_COGIRO)):
        python, compiled = CablePlant(robot), CablePlant(robot)
        python._real_plant = None
        assert compiled._real_plant is not None
        counts, _ = _homed_counts(robot, X0)
        rng = np.random.default_rng(1)
        for _ in range(50):
            x = make_state(X0, rng.normal(0, 0.1, 6))
            x[4:7] += rng.normal(0, 0.01, 3)
            l = counts + rng.normal(0, 0.003, len(counts))
            np.testing.assert_array_equal(
                compiled._real_derivatives(x, l), python._real_derivatives(x, l)
            )
            for a, b in zip(
                compiled.real_tensions(x, l), python.real_tensions(x, l), strict=True
            ):
                np.testing.assert_array_equal(a, b)


def test_a_broken_heavy_cable_pulls_nothing():
    plant = CablePlant(HEAVY)
    counts, _ = _homed_counts(HEAVY, X0_COGIRO)
    counts[2] = math.inf
    tension, winch = plant.real_tensions(make_state(X0_COGIRO), counts)
    assert tension[2] == 0.0 and winch[2] == 0.0
    assert np.all(tension[[0, 1, 3]] > 0)


def _simulate(robot, lengths, X_WP, duration, config):
    builder = DiagramBuilder()
    plant = builder.AddSystem(CablePlant(robot))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(lengths)))
    builder.Connect(source.get_output_port(), plant.cable_length_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(config.accuracy)
    simulator.get_mutable_integrator().set_maximum_step_size(config.max_step_size)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.set_state(context, X_WP)
    energies = []
    for t in np.linspace(0, duration, 11):
        simulator.AdvanceTo(t)
        x = context.get_continuous_state_vector().CopyToVector()
        energies.append(sum(plant.energy(x, lengths).values()))
    return plant, x, np.array(energies)


@pytest.mark.parametrize(
    "changes",
    [
        dict(pulley_radius_m=[0.015], pulley_axis_W=[[0.0, 0.0, 1.0]]),
        dict(cable_mass_per_length_kg_per_m=[0.02]),
    ],
    ids=["pulleys", "sag"],
)
def test_no_energy_is_created_at_fixed_lengths_without_damping(changes):
    """Undamped and at fixed lengths, kinetic + gravity + the cables'
    potential (the path's stretch; a heavy span's strain and weight) keeps
    its value as the platform swings."""
    robot = ACROBOT.with_changes(cable_damping_Ns_per_m=[0.0], **changes)
    counts, _ = _homed_counts(robot, X0_ACROBOT, tau_min=2.0)
    X_start = pose_from_xyz_rxyz_deg([0.212, 0.108, 0.27], [-16.0, 12.0, 5.0])
    config = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-9)
    config.max_step_size = 0.002
    _, _, energies = _simulate(robot, counts, X_start, 0.5, config)
    # The platform swings with about 0.1 J of kinetic energy.
    assert np.ptp(energies) < 1e-7


def test_a_platform_hanging_on_sagging_cables_is_in_balance():
    """CoGiRo on 0.25 kg/m cables settles at rest; there the cables' end
    forces (each checked against a lumped-mass chain of its own span) hold
    the platform's weight and give no torque about its CoM."""
    counts, _ = _homed_counts(HEAVY, X0_COGIRO, tau_min=100.0)
    config = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-6)
    config.max_step_size = 0.01
    # Sagging cables damp only their strain rate: slow to settle.
    plant, x, _ = _simulate(HEAVY, counts, X0_COGIRO, 8.0, config)
    assert np.linalg.norm(x[7:]) < 1e-4  # at rest
    X = pose_from_state(x)
    weight = HEAVY.mass * 9.81
    wrench = net_wrench(HEAVY, X, counts)
    assert np.linalg.norm(wrench[3:]) < 1e-4 * weight
    assert np.linalg.norm(wrench[:3]) < 1e-4 * weight
    # Each force is the span's: a chain of 32 masses within its O(1/N²).
    f, tau_B, _ = end_forces(HEAVY, X, counts)
    p_WC, _ = exit_points(HEAVY, X)
    p_WB = X.translation() + HEAVY.p_PB @ X.rotation().matrix().T
    chain = _test_chain()
    w = 0.25 * 9.81
    total = np.zeros(3)
    at_rest = np.concatenate([x[:7], np.zeros(6)])  # without damping's share
    forces = plant.cable_forces(at_rest, counts)
    for i in range(HEAVY.num_cables):
        g = p_WB[i] - p_WC[i]
        h = math.hypot(g[0], g[1])
        # The same span, warm or cold: within Newton's tolerance (EA/L · tol).
        np.testing.assert_allclose(forces[i][1], f[i], rtol=1e-8)
        L = _span_length(HEAVY, X, counts, i)
        fx, fz = chain(h, g[2], L, float(HEAVY.EA[i]), w, 32)
        chain_force = np.array([fx * g[0] / h, fx * g[1] / h, fz])
        assert np.linalg.norm(chain_force - f[i]) < 2e-3 * tau_B[i]
        total += chain_force
    assert np.linalg.norm(total + [0, 0, -weight]) < 2e-3 * weight


def _span_length(robot, X, counts, i):
    """The unstretched span of cable i at rest (l_true less its arc)."""
    p_WC, beta = exit_points(robot, X)
    p_WB = X.translation() + robot.p_PB @ X.rotation().matrix().T
    g = p_WB[i] - p_WC[i]
    lt = robot.drum_scale[i] * counts[i] + robot.length_offset[i]
    w = robot.cable_mass_per_length[i] * 9.81
    span = solve_span(
        math.hypot(g[0], g[1]),
        g[2],
        lt,
        robot.EA[i],
        w,
        robot.pulley_radius[i] * beta[i],
    )
    return span.L


def _pull(plant, x, l, i):
    """Cable i's pull on B_i along its chord C_i B_i (N), and that chord."""
    p_WB, f_B, p_WC, _, _ = plant.cable_forces(x, l)[i]
    u = (np.asarray(p_WB) - p_WC) / np.linalg.norm(np.subtract(p_WB, p_WC))
    return -np.dot(f_B, u), u


@pytest.mark.parametrize("slack_m", [0.0, 0.2], ids=["taut", "sagging"])
def test_a_heavy_cables_damping_is_its_strain_rate_along_the_chord(slack_m):
    """The platform moving along cable 1's chord at ḋ: the damped cable's
    force less the undamped one is −c (l/EA) (dτ/dt) u_CB, dτ/dt the
    undamped pull's rate by a central difference in time: near c ḋ for a
    taut cable, much less for a sagging one, whose chord moves with little
    strain. It takes energy: ḋ and the damping's pull have one sign."""
    heavy = COGIRO.with_changes(cable_mass_per_length_kg_per_m=[0.25])
    undamped = CablePlant(heavy.with_changes(cable_damping_Ns_per_m=[0.0]))
    damped = CablePlant(heavy)
    counts, _ = _homed_counts(heavy, X0_COGIRO, tau_min=100.0)
    counts[0] += slack_m
    _, u = _pull(undamped, make_state(X0_COGIRO), counts, 0)
    d_dot = 0.05  # m/s, away from the pulley
    x = make_state(X0_COGIRO, np.concatenate([np.zeros(3), d_dot * u]))
    dt = 1e-6
    ahead, behind = x.copy(), x.copy()
    ahead[4:7] += dt * d_dot * u
    behind[4:7] -= dt * d_dot * u
    rate = (
        _pull(undamped, ahead, counts, 0)[0] - _pull(undamped, behind, counts, 0)[0]
    ) / (2 * dt)
    damping = _pull(damped, x, counts, 0)[0] - _pull(undamped, x, counts, 0)[0]
    c, EA = heavy.damping[0], heavy.EA[0]
    assert damping == pytest.approx(c * counts[0] / EA * rate, rel=1e-5)
    assert damping > 0
    s = damping / (c * d_dot)
    # 100 N on 15 m of 0.25 kg/m rope still sags: s is well under 1.
    assert (0.3 < s < 1.0) if slack_m == 0.0 else (0 < s < 0.1)


def test_a_sagging_heavy_cable_moving_towards_its_pulley_still_pulls():
    """Slack by 0.2 m and its end moving towards the pulley at 0.5 m/s, a
    0.25 kg/m cable's damping takes a little of its weight's pull, never
    all of it."""
    heavy = COGIRO.with_changes(cable_mass_per_length_kg_per_m=[0.25])
    plant = CablePlant(heavy)
    counts, _ = _homed_counts(heavy, X0_COGIRO, tau_min=100.0)
    counts[0] += 0.2
    _, u = _pull(plant, make_state(X0_COGIRO), counts, 0)
    still = plant.cable_forces(make_state(X0_COGIRO), counts)[0][3]
    moving = make_state(X0_COGIRO, np.concatenate([np.zeros(3), -0.5 * u]))
    tau_B = plant.cable_forces(moving, counts)[0][3]
    assert 0.5 * still < tau_B < still
