"""CablePlant: alone on its context, in small diagrams, and against an
independent Newton-Euler integration by scipy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from cdpr_drake.assembly.plant_demo import (
    LengthProfile,
    initial_pose,
    scripted_length_profile,
)
from cdpr_drake.model.kinematics import (
    cable_lengths,
    gravity_wrench,
    pretensioned_lengths,
    static_tensions,
    unstretched_lengths,
    wrench_matrix,
)
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems.plant import CablePlant, make_state, pose_from_state

ROBOT = load_robot()
X_WP0 = initial_pose()
MG = ROBOT.mass * 9.81
TIGHT = SimulatorConfig(
    integration_scheme="runge_kutta5", accuracy=1e-10, max_step_size=0.005
)


def _simulate(robot, lengths, X_WP, duration, V_WP_W=None, config=TIGHT):
    """The plant under a length source (a vector or a PiecewisePolynomial)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(CablePlant(robot))
    if isinstance(lengths, PiecewisePolynomial):
        source = builder.AddSystem(TrajectorySource(lengths))
    else:
        source = builder.AddSystem(ConstantVectorSource(np.asarray(lengths)))
    builder.Connect(source.get_output_port(), plant.cable_length_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    from pydrake.systems.analysis import ApplySimulatorConfig

    ApplySimulatorConfig(config, simulator)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.set_state(plant_context, X_WP, V_WP_W)
    return simulator, plant, plant_context


# --- the system alone ------------------------------------------------------


def test_ports_and_no_feedthrough_to_pose():
    plant = CablePlant(ROBOT)
    assert plant.num_continuous_states() == 13
    u = plant.cable_length_input.get_index()
    assert not plant.HasDirectFeedthrough(u, plant.X_WP_output.get_index())
    assert not plant.HasDirectFeedthrough(u, plant.V_WP_W_output.get_index())
    assert not plant.HasDirectFeedthrough(u, plant.state_output.get_index())


def test_tension_of_one_cable_by_hand():
    """τ = (EA/l)(d − l) + c ḋ, with ḋ = u · (v + ω × r), computed by hand."""
    plant = CablePlant(ROBOT)
    context = plant.CreateDefaultContext()
    V = np.array([0.1, -0.2, 0.05, 0.01, 0.02, -0.03])
    plant.set_state(context, X_WP0, V)
    d = cable_lengths(ROBOT, X_WP0)
    l = d + 0.05  # all slack ...
    l[0] = d[0] - 0.002  # ... but C1, stretched by 2 mm
    plant.cable_length_input.FixValue(context, l)
    tau = plant.tension_output.Eval(context)
    r = X_WP0.rotation().matrix() @ ROBOT.p_PB[0]
    u = (X_WP0.translation() + r - ROBOT.p_WA[0]) / d[0]
    d_dot = u @ (V[3:] + np.cross(V[:3], r))
    expected = ROBOT.EA[0] / l[0] * 0.002 + ROBOT.damping[0] * d_dot
    assert tau[0] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_array_equal(tau[1:], 0.0)


def test_derivatives_at_rest_in_equilibrium_are_zero():
    plant = CablePlant(ROBOT)
    context = plant.CreateDefaultContext()
    plant.set_state(context, X_WP0)
    l, tau = pretensioned_lengths(ROBOT, X_WP0)
    plant.cable_length_input.FixValue(context, l)
    np.testing.assert_allclose(plant.tension_output.Eval(context), tau, rtol=1e-9)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(xdot, 0.0, atol=1e-9)


def test_free_fall_when_every_cable_is_slack():
    plant = CablePlant(ROBOT)
    context = plant.CreateDefaultContext()
    V = np.array([0.3, 0.0, -0.2, 0.1, 0.0, 0.0])
    plant.set_state(context, X_WP0, V)
    plant.cable_length_input.FixValue(context, cable_lengths(ROBOT, X_WP0) + 0.1)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(xdot[10:13], [0, 0, -9.81], atol=1e-12)  # CoM = P
    # Torque-free: I ω̇ = −ω × I ω in P.
    R = X_WP0.rotation().matrix()
    w_P = R.T @ V[:3]
    I = ROBOT.I_Scm_P
    np.testing.assert_allclose(
        R.T @ xdot[7:10], np.linalg.solve(I, -np.cross(w_P, I @ w_P)), atol=1e-12
    )


@settings(max_examples=200, deadline=None)
@given(
    xyz=st.tuples(*[st.floats(-0.3, 0.3)] * 2, st.floats(0.1, 0.8)),
    rpy=st.tuples(*[st.floats(-0.6, 0.6)] * 3),
    V=st.lists(st.floats(-2, 2), min_size=6, max_size=6),
    dl=st.lists(st.floats(-0.05, 0.05), min_size=8, max_size=8),
)
def test_cables_never_push(xyz, rpy, V, dl):
    plant = CablePlant(ROBOT)
    X = RigidTransform(RollPitchYaw(rpy), xyz)
    d = cable_lengths(ROBOT, X)
    l = d + np.asarray(dl)
    tau = np.asarray(plant.cable_tensions(make_state(X, V).tolist(), l.tolist()))
    assert np.all(tau >= 0.0)
    # 1e-12 m of margin: d computed here and in the plant may differ by an ulp,
    # and right at d = l the damping term decides.
    assert np.all(tau[d <= l - 1e-12] == 0.0)
    # Elsewhere, the cable law by numpy (an independent evaluation).
    p_WB = X.multiply(ROBOT.p_PB.T).T
    u = (p_WB - ROBOT.p_WA) / d[:, None]
    v_WB = np.asarray(V[3:]) + np.cross(V[:3], p_WB - X.translation())
    law = ROBOT.EA / l * (d - l) + ROBOT.damping * np.sum(u * v_WB, axis=1)
    taut = d > l + 1e-12
    np.testing.assert_allclose(tau[taut], np.maximum(law[taut], 0.0), atol=1e-9)


# --- small diagrams ----------------------------------------------------------


def test_static_equilibrium_matches_independent_static_solution():
    """Pretensioned at X_WP0, released 5 mm and 1° off: the platform settles
    where the tensions balance gravity, and that pose solves the statics of
    the same unstretched lengths (least squares, independent of the integrator)."""
    l, _ = pretensioned_lengths(ROBOT, X_WP0)
    start = RigidTransform(
        RollPitchYaw(np.radians([1.0, 0.0, 0.0])).ToRotationMatrix() @ X_WP0.rotation(),
        X_WP0.translation() + [0.005, 0.0, -0.003],
    )
    simulator, plant, context = _simulate(ROBOT, l, start, 4.0)
    simulator.AdvanceTo(4.0)
    X = plant.X_WP_output.Eval(context)
    tau = plant.tension_output.Eval(context)
    residual = wrench_matrix(ROBOT, X) @ tau + gravity_wrench(ROBOT, X)
    assert np.linalg.norm(residual) < 1e-3 * MG
    assert np.all(tau > 0)

    def statics(z):
        Xz = RigidTransform(
            RollPitchYaw(z[3:]).ToRotationMatrix() @ X_WP0.rotation(),
            X_WP0.translation() + z[:3],
        )
        d = cable_lengths(ROBOT, Xz)
        t = np.where(d > l, ROBOT.EA / l * (d - l), 0.0)
        return (wrench_matrix(ROBOT, Xz) @ t + gravity_wrench(ROBOT, Xz)) / MG

    z = least_squares(statics, np.full(6, 1e-3), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    d_static = cable_lengths(
        ROBOT,
        RigidTransform(
            RollPitchYaw(z[3:]).ToRotationMatrix() @ X_WP0.rotation(),
            X_WP0.translation() + z[:3],
        ),
    )
    tau_static = ROBOT.EA / l * (d_static - l)
    np.testing.assert_allclose(tau, tau_static, atol=1e-3 * MG)
    assert np.linalg.norm(X.translation() - X_WP0.translation() - z[:3]) < 1e-5


def test_fig3_slack_cable_pays_in_without_force_and_taut_cable_moves():
    """Paper Fig. 3: a cable 12 cm slack paid in at 0.12 m/s for 1 s ends
    exactly taut and never pulls; the same command on a taut cable moves the
    platform. Cables 2–8 hold the platform meanwhile."""
    tau7 = static_tensions(ROBOT, X_WP0, tau_min=1.0, cables=range(1, 8))
    l_held = unstretched_lengths(ROBOT, X_WP0, tau7)
    d1 = cable_lengths(ROBOT, X_WP0)[0]
    l0 = l_held.copy()
    l0[0] = d1 + 0.12
    l1 = l0.copy()
    l1[0] = d1
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.column_stack([l0, l1]))
    simulator, plant, context = _simulate(ROBOT, ramp, X_WP0, 1.0)
    max_tension_c1 = 0.0
    for t in np.linspace(0.01, 1.0, 100):
        simulator.AdvanceTo(t)
        max_tension_c1 = max(max_tension_c1, plant.tension_output.Eval(context)[0])
    assert max_tension_c1 == 0.0
    X = plant.X_WP_output.Eval(context)
    assert np.linalg.norm(X.translation() - X_WP0.translation()) < 1e-6

    # Taut: C1 pretensioned, then shortened by 0.12 m in 1 s.
    l_taut, _ = pretensioned_lengths(ROBOT, X_WP0)
    l_end = l_taut.copy()
    l_end[0] -= 0.12
    ramp = PiecewisePolynomial.FirstOrderHold(
        [0.0, 1.0], np.column_stack([l_taut, l_end])
    )
    simulator, plant, context = _simulate(ROBOT, ramp, X_WP0, 1.0)
    simulator.AdvanceTo(1.0)
    X = plant.X_WP_output.Eval(context)
    moved = np.linalg.norm(X.translation() - X_WP0.translation())
    assert moved > 0.03
    # The platform moved towards A1: C1's distance shrank with its length.
    assert cable_lengths(ROBOT, X)[0] < d1 - 0.08


def test_c1_c2_slack_by_4cm_cables_3_to_8_hold():
    """With C1 and C2 lengthened by 4 cm at the initial pose, the six others
    carry the platform: C1, C2 read zero, and the six tensions equal the
    linear solve W₃₋₈ τ = −w_g at the settled pose."""
    l, _ = pretensioned_lengths(ROBOT, X_WP0)
    l[[0, 1]] += 0.04
    simulator, plant, context = _simulate(ROBOT, l, X_WP0, 4.0)
    simulator.AdvanceTo(4.0)
    X = plant.X_WP_output.Eval(context)
    tau = plant.tension_output.Eval(context)
    np.testing.assert_array_equal(tau[[0, 1]], 0.0)
    assert np.all(tau[2:] > 0.5)
    six = np.linalg.solve(wrench_matrix(ROBOT, X)[:, 2:], -gravity_wrench(ROBOT, X))
    np.testing.assert_allclose(tau[2:], six, atol=1e-3 * MG)
    d = cable_lengths(ROBOT, X)
    assert np.all(d[[0, 1]] < l[[0, 1]])


def test_energy_is_conserved_without_damping():
    robot = ROBOT.with_changes(cable_damping_Ns_per_m=[0.0])
    plant = CablePlant(robot)
    l, _ = pretensioned_lengths(robot, X_WP0)
    l[[4, 5]] += 0.002  # C5, C6 dip in and out of slack as it swings
    V = np.array([0.2, -0.1, 0.3, 0.05, -0.04, 0.06])
    simulator, plant, context = _simulate(robot, l, X_WP0, 2.0, V)
    E0 = sum(
        plant.energy(context.get_continuous_state_vector().CopyToVector(), l).values()
    )
    energies = []
    for t in np.linspace(0.1, 2.0, 20):
        simulator.AdvanceTo(t)
        x = context.get_continuous_state_vector().CopyToVector()
        energies.append(sum(plant.energy(x, l).values()))
    kinetic0 = 0.5 * ROBOT.mass * V[3:] @ V[3:]
    assert kinetic0 > 0.005  # the test has something to conserve
    assert np.max(np.abs(np.array(energies) - E0)) < 1e-6


# --- against an independent integration --------------------------------------


def _reference_rhs(robot, profile: LengthProfile):
    """Newton-Euler for the CoM with scipy's Rotation, body-frame ω: a
    different formulation from the plant's, sharing only the cable law."""
    I, I_inv = robot.I_Scm_P, np.linalg.inv(robot.I_Scm_P)
    g = np.array([0, 0, -9.81])

    def rhs(t, y):
        p_cm, q_xyzw, v_cm, w_B = y[0:3], y[3:7], y[7:10], y[10:13]
        R = Rotation.from_quat(q_xyzw / np.linalg.norm(q_xyzw)).as_matrix()
        w_W = R @ w_B
        r = (robot.p_PB - robot.p_PScm) @ R.T  # CoM → B_i in W
        p_B = p_cm + r
        v_B = v_cm + np.cross(w_W, r)
        ab = p_B - robot.p_WA
        d = np.linalg.norm(ab, axis=1)
        u = ab / d[:, None]
        l = profile(t)
        tau = robot.EA / l * (d - l) + robot.damping * np.sum(u * v_B, axis=1)
        tau = np.where((d > l) & (tau > 0), tau, 0.0)
        f = -tau[:, None] * u
        torque_B = R.T @ np.sum(np.cross(r, f), axis=0)
        dw_B = I_inv @ (torque_B - np.cross(w_B, I @ w_B))
        x, y_, z, w = q_xyzw
        Omega = 0.5 * np.array(
            [[w, -z, y_], [z, w, -x], [-y_, x, w], [-x, -y_, -z]]
        )  # q̇ for a body-frame ω, scalar-last
        return np.concatenate([v_cm, Omega @ w_B, f.sum(axis=0) / robot.mass + g, dw_B])

    return rhs


def test_agrees_with_scipy_solve_ivp_through_slack_and_taut_motion():
    """2 s of the demo profile (C1, C2 go slack at 0.5–1 s) against DOP853 at
    tight tolerance: the platform origin agrees to 0.1 mm."""
    profile = scripted_length_profile(ROBOT)
    T = 2.0
    simulator, plant, context = _simulate(
        ROBOT,
        profile.trajectory(),
        X_WP0,
        T,
        config=SimulatorConfig(
            integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.01
        ),
    )
    R0 = X_WP0.rotation().matrix()
    y = np.concatenate(
        [
            X_WP0.translation() + R0 @ ROBOT.p_PScm,
            Rotation.from_matrix(R0).as_quat(),
            np.zeros(6),
        ]
    )
    rhs = _reference_rhs(ROBOT, profile)
    times = np.linspace(0.1, T, 20)
    knots = [k for k in profile.t if 0 < k < T] + [T]
    ref, t0 = {}, 0.0
    for t1 in knots:  # integrate knot to knot: the profile has kinks there
        sol = solve_ivp(
            rhs,
            (t0, t1),
            y,
            method="DOP853",
            rtol=1e-11,
            atol=1e-12,
            dense_output=True,
        )
        for t in times[(times > t0 - 1e-12) & (times <= t1 + 1e-12)]:
            ref[round(t, 9)] = sol.sol(t)
        y, t0 = sol.y[:, -1], t1
    worst = 0.0
    saw_slack = False
    for t in times:
        simulator.AdvanceTo(t)
        X = plant.X_WP_output.Eval(context)
        yr = ref[round(t, 9)]
        R = Rotation.from_quat(yr[3:7]).as_matrix()
        p_ref = yr[0:3] - R @ ROBOT.p_PScm
        worst = max(worst, np.linalg.norm(X.translation() - p_ref))
        saw_slack |= bool(np.any(plant.tension_output.Eval(context) == 0.0))
    assert saw_slack
    assert worst < 1e-4


def test_pose_from_state_round_trip():
    x = make_state(X_WP0, np.arange(6.0))
    X = pose_from_state(x)
    assert X.IsNearlyEqualTo(X_WP0, 1e-12)
