"""Tests of cdpr_drake.systems.control: eq. 2 (VisualServoLaw), eq. 3–4 (Adjoint),
eq. 5–6 (CableJacobian), the pose estimator of Sec. II, and eq. 8 through a
small diagram."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.control import (
    TWIST_SWAP,
    AdaptiveGain,
    adjoint_matrix,
    rotation_from_theta_u,
    se3_exp,
)
from cdpr_drake.model.features import (
    drake_twist,
    features_from_pose,
    interaction_matrix,
    paper_twist,
    skew,
)
from cdpr_drake.model.kinematics import cable_lengths, jacobian, pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import load_robot
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
)

PERIOD = 0.04  # 25 Hz
LAMBDA = 0.6
# The paper's initial and desired tag poses in the camera (docs/notes.md, section 4).
X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CdT = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
# A camera mount below the platform, looking down, off centre.
X_PC = RigidTransform(RotationMatrix.MakeXRotation(np.pi - 0.1), [0.03, -0.02, -0.05])


def _s_star():
    return features_from_pose(X_CdT, X_CdT)[0]


def _fix_vs_inputs(law, context, s, Z, tu, visible=1.0):
    law.features_input.FixValue(context, s)
    law.depth_input.FixValue(context, [Z])
    law.theta_u_CdC_input.FixValue(context, tu)
    law.visible_input.FixValue(context, [visible])


def _update_and_read(system, context, output_port):
    """Applies the system's periodic discrete update to `context` and returns
    the output port's value afterwards."""
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return output_port.Eval(context)


def _exp_body_twist(V, t) -> RigidTransform:
    """exp(t V^) for the body twist V = [ω; v], via the 4×4 matrix exponential
    (independent of se3_exp)."""
    T = np.zeros((4, 4))
    T[:3, :3] = skew(V[:3])
    T[:3, 3] = V[3:]
    return RigidTransform(expm(t * T))


# --- VisualServoLaw (eq. 2) ---------------------------------------------------


def test_vs_law_eq2_at_the_initial_pose():
    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    law = VisualServoLaw(PERIOD, LAMBDA, _s_star())
    context = law.CreateDefaultContext()
    _fix_vs_inputs(law, context, s, Z, tu)
    V_C_C = _update_and_read(law, context, law.V_C_C_output)

    # By hand: L_s from the true R_CdC (scipy), solved by LU, not the closed
    # form inverse.
    R_CdC = Rotation.from_rotvec(tu).as_matrix()
    e = s - _s_star()
    v_c = -LAMBDA * np.linalg.solve(interaction_matrix(R_CdC, s[3], s[4], Z), e)
    np.testing.assert_allclose(V_C_C[:3], v_c[3:], atol=1e-12)  # ω first
    np.testing.assert_allclose(V_C_C[3:], v_c[:3], atol=1e-12)


@pytest.mark.parametrize("pose", ["initial", "midway"])
def test_vs_law_gives_exponential_decrease_with_an_ideal_model(pose):
    """ė = L_s v_c = −λ e (eq. 1) when L̂_s = L_s."""
    X_CT = (
        X_CT0
        if pose == "initial"
        else pose_from_xyz_rxyz_deg([-0.02, 0.03, 0.3], [172, -5, 160])
    )
    s, Z, tu = features_from_pose(X_CT, X_CdT)
    law = VisualServoLaw(PERIOD, LAMBDA, _s_star())
    context = law.CreateDefaultContext()
    _fix_vs_inputs(law, context, s, Z, tu)
    V_C_C = _update_and_read(law, context, law.V_C_C_output)
    L_s = interaction_matrix((X_CdT @ X_CT.inverse()).rotation(), s[3], s[4], Z)
    np.testing.assert_allclose(
        L_s @ paper_twist(V_C_C), -LAMBDA * (s - _s_star()), atol=1e-12
    )


def test_vs_law_at_the_goal_is_zero():
    s, Z, tu = features_from_pose(X_CdT, X_CdT)
    law = VisualServoLaw(PERIOD, LAMBDA, s)
    context = law.CreateDefaultContext()
    _fix_vs_inputs(law, context, s, Z, tu)
    np.testing.assert_array_equal(
        _update_and_read(law, context, law.V_C_C_output), np.zeros(6)
    )


def test_vs_law_stops_when_the_target_is_lost():
    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    law = VisualServoLaw(PERIOD, LAMBDA, _s_star())
    context = law.CreateDefaultContext()
    _fix_vs_inputs(law, context, s, Z, tu, visible=1.0)
    assert np.linalg.norm(_update_and_read(law, context, law.V_C_C_output)) > 0.01
    # Lost: the held twist goes to zero at the next update, even if the last
    # features (here garbage) are still on the port.
    _fix_vs_inputs(law, context, np.full(6, np.nan), np.nan, np.full(3, np.nan), 0.0)
    np.testing.assert_array_equal(
        _update_and_read(law, context, law.V_C_C_output), np.zeros(6)
    )


def test_adaptive_gain():
    g = AdaptiveGain(gain_at_zero=4.0, gain_at_infinity=0.4, slope_at_zero=30.0)
    assert g(0.0) == pytest.approx(4.0)
    assert g(1e3) == pytest.approx(0.4)
    h = 1e-7
    assert (g(h) - g(0.0)) / h == pytest.approx(-30.0, rel=1e-5)
    assert AdaptiveGain(0.6, 0.6, 10.0)(0.3) == 0.6

    # The law with the adaptive gain is the law with the constant λ(‖e‖).
    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    e_norm = np.linalg.norm(s - _s_star())
    V = {}
    for name, law in {
        "adaptive": VisualServoLaw(PERIOD, LAMBDA, _s_star(), adaptive=g),
        "constant": VisualServoLaw(PERIOD, g(e_norm), _s_star()),
    }.items():
        context = law.CreateDefaultContext()
        _fix_vs_inputs(law, context, s, Z, tu)
        V[name] = _update_and_read(law, context, law.V_C_C_output)
    np.testing.assert_allclose(V["adaptive"], V["constant"], atol=1e-14)


def test_vs_law_output_is_held_and_has_no_feedthrough():
    law = VisualServoLaw(PERIOD, LAMBDA, _s_star())
    for i in range(law.num_input_ports()):
        assert not law.HasDirectFeedthrough(i, law.V_C_C_output.get_index())
    assert law.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == PERIOD

    simulator = Simulator(law)
    context = simulator.get_mutable_context()
    s0, Z0, tu0 = features_from_pose(X_CT0, X_CdT)
    _fix_vs_inputs(law, context, s0, Z0, tu0)
    np.testing.assert_array_equal(law.V_C_C_output.Eval(context), np.zeros(6))
    simulator.AdvanceTo(0.5 * PERIOD)  # the update at t = 0 has run
    V0 = law.V_C_C_output.Eval(context).copy()
    np.testing.assert_allclose(V0, law.camera_twist(s0, Z0, tu0), atol=1e-15)
    # New features between updates do not reach the output until t = T.
    s1, Z1, tu1 = features_from_pose(
        pose_from_xyz_rxyz_deg([0.0, 0.05, 0.3], [170, 0, 160]), X_CdT
    )
    _fix_vs_inputs(law, context, s1, Z1, tu1)
    simulator.AdvanceTo(0.9 * PERIOD)
    np.testing.assert_array_equal(law.V_C_C_output.Eval(context), V0)
    simulator.AdvanceTo(1.1 * PERIOD)
    np.testing.assert_allclose(
        law.V_C_C_output.Eval(context), law.camera_twist(s1, Z1, tu1), atol=1e-15
    )


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(period=0.0), "period"),
        (dict(lambda_gain=-0.1), "lambda_gain"),
        (dict(lambda_gain=np.nan), "lambda_gain"),
        (dict(s_desired=np.zeros(5)), "s_desired"),
        (dict(adaptive=AdaptiveGain(0.2, 0.4, 1.0)), "adaptive.gain_at_zero"),
        (dict(adaptive=AdaptiveGain(4.0, 0.4, -1.0)), "adaptive.slope_at_zero"),
    ],
)
def test_vs_law_config_errors(kwargs, field):
    args = dict(period=PERIOD, lambda_gain=LAMBDA, s_desired=np.zeros(6)) | kwargs
    with pytest.raises(ConfigError, match=f"^{field}:"):
        VisualServoLaw(**args)


def test_rotation_from_theta_u_matches_scipy():
    for tu in ([0.0, 0.0, 0.0], [1e-8, 0.0, -2e-8], [0.3, -0.2, 0.9], [0, 0, 3.1]):
        np.testing.assert_allclose(
            rotation_from_theta_u(tu),
            Rotation.from_rotvec(tu).as_matrix(),
            atol=1e-14,
        )


# --- Adjoint (eq. 3-4) --------------------------------------------------------


def test_adjoint_is_the_rigid_body_shift():
    """V_P_P is the twist of P when C moves rigidly with P, computed with
    Drake's SpatialVelocity algebra."""
    rng = np.random.default_rng(4)
    X_PC_rand = RigidTransform(
        RotationMatrix(Rotation.random(random_state=5).as_matrix()),
        rng.normal(size=3) * 0.1,
    )
    adjoint = Adjoint(X_PC_rand)
    context = adjoint.CreateDefaultContext()
    for _ in range(5):
        V_C_C = rng.normal(size=6)
        adjoint.V_C_C_input.FixValue(context, V_C_C)
        # Re-express the camera's twist in P, then shift it from Co to Po.
        V_WC_P = SpatialVelocity(w=V_C_C[:3], v=V_C_C[3:]).Rotate(X_PC_rand.rotation())
        V_WP_P = V_WC_P.Shift(-X_PC_rand.translation())
        np.testing.assert_allclose(
            adjoint.V_P_P_output.Eval(context), V_WP_P.get_coeffs(), atol=1e-14
        )


def test_adjoint_matrix_is_eq4_in_paper_order():
    A_d = adjoint_matrix(X_PC)
    R_PC, p_PC = X_PC.rotation().matrix(), X_PC.translation()
    np.testing.assert_array_equal(A_d[:3, :3], R_PC)
    np.testing.assert_allclose(A_d[:3, 3:], np.cross(p_PC, R_PC.T).T, atol=1e-15)
    np.testing.assert_array_equal(A_d[3:, :3], np.zeros((3, 3)))
    np.testing.assert_array_equal(A_d[3:, 3:], R_PC)
    # The system applies the same map to Drake-order twists.
    adjoint = Adjoint(X_PC)
    context = adjoint.CreateDefaultContext()
    v_c = np.array([0.1, -0.2, 0.05, 0.3, 0.0, -0.4])  # paper order [v; ω]
    adjoint.V_C_C_input.FixValue(context, drake_twist(v_c))
    np.testing.assert_allclose(
        paper_twist(adjoint.V_P_P_output.Eval(context)), A_d @ v_c, atol=1e-15
    )


def test_adjoint_by_hand():
    """A camera at p_PC = (0.1, 0, 0) with the axes of P, spinning about z at
    1 rad/s about its own origin (v_C = 0): P's origin, 0.1 m from the axis,
    moves at ω × p_CP = ẑ × (−0.1 x̂) = −0.1 ŷ."""
    adjoint = Adjoint(RigidTransform([0.1, 0.0, 0.0]))
    context = adjoint.CreateDefaultContext()
    adjoint.V_C_C_input.FixValue(context, [0, 0, 1, 0, 0, 0])
    np.testing.assert_allclose(
        adjoint.V_P_P_output.Eval(context), [0, 0, 1, 0, -0.1, 0], atol=1e-15
    )


def test_adjoint_feedthrough():
    adjoint = Adjoint(X_PC)
    assert adjoint.HasDirectFeedthrough(0, 0)
    with pytest.raises(ConfigError, match="^X_PC:"):
        Adjoint(np.eye(4))


def test_twist_swap_matches_paper_twist():
    V = np.arange(6.0)
    np.testing.assert_array_equal(TWIST_SWAP @ V, paper_twist(V))
    np.testing.assert_array_equal(TWIST_SWAP @ TWIST_SWAP, np.eye(6))


# --- CableJacobian (eq. 5-6) --------------------------------------------------


def test_cable_jacobian_by_finite_differences():
    robot = load_robot()
    block = CableJacobian(robot)
    context = block.CreateDefaultContext()
    V_P_P = np.array([0.2, -0.1, 0.3, 0.05, 0.02, -0.04])  # [ω; v] in P
    block.V_P_P_input.FixValue(context, V_P_P)
    block.X_WP_hat_input.FixValue(context, X_WP0)
    l_dot = block.cable_velocity_output.Eval(context)
    assert l_dot.shape == (robot.num_cables,)

    h = 1e-6
    l_plus = cable_lengths(robot, X_WP0 @ _exp_body_twist(V_P_P, h))
    l_minus = cable_lengths(robot, X_WP0 @ _exp_body_twist(V_P_P, -h))
    np.testing.assert_allclose(l_dot, (l_plus - l_minus) / (2 * h), atol=1e-8)


def test_cable_jacobian_feedthrough():
    block = CableJacobian(load_robot())
    out = block.cable_velocity_output.get_index()
    assert block.HasDirectFeedthrough(block.V_P_P_input.get_index(), out)
    assert block.HasDirectFeedthrough(block.X_WP_hat_input.get_index(), out)


# --- PoseEstimator (Sec. II) --------------------------------------------------


@pytest.mark.parametrize(
    "V", [[0.3, -0.2, 0.5, 0.04, -0.03, 0.02], [0, 0, 0, 0.1, 0.2, -0.1], [0] * 6]
)
def test_pose_estimator_integrates_a_constant_twist_exactly(V):
    V = np.asarray(V, dtype=float)
    estimator = PoseEstimator(PERIOD, X_WP0)
    context = estimator.CreateDefaultContext()
    estimator.V_P_P_input.FixValue(context, V)
    N = 50
    for _ in range(N):
        context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    X_expected = X_WP0 @ _exp_body_twist(V, N * PERIOD)  # the screw motion
    X_WP_hat = estimator.X_WP_hat_output.Eval(context)
    np.testing.assert_allclose(
        X_WP_hat.GetAsMatrix4(), X_expected.GetAsMatrix4(), atol=1e-12
    )
    np.testing.assert_allclose(
        estimator.p_WP_hat_output.Eval(context), X_expected.translation(), atol=1e-12
    )
    q = estimator.quat_WP_hat_output.Eval(context)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(
        RotationMatrix(Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix()).matrix(),
        X_expected.rotation().matrix(),
        atol=1e-12,
    )


def test_pose_estimator_timing_in_a_simulator():
    """Updates at t = 0, T, 2T, ...: after AdvanceTo(k T + ε) the estimate has
    integrated k + 1 periods. The initial output is X_WP0."""
    V = np.array([0.0, 0.0, 0.5, 0.1, 0.0, 0.0])
    estimator = PoseEstimator(PERIOD, X_WP0)
    simulator = Simulator(estimator)
    context = simulator.get_mutable_context()
    estimator.V_P_P_input.FixValue(context, V)
    np.testing.assert_allclose(
        estimator.X_WP_hat_output.Eval(context).GetAsMatrix4(),
        X_WP0.GetAsMatrix4(),
        atol=1e-15,
    )
    simulator.AdvanceTo(2.5 * PERIOD)
    np.testing.assert_allclose(
        estimator.X_WP_hat_output.Eval(context).GetAsMatrix4(),
        (X_WP0 @ _exp_body_twist(V, 3 * PERIOD)).GetAsMatrix4(),
        atol=1e-12,
    )


def test_se3_exp_small_angle_branch():
    for V in ([1e-6, -2e-6, 1e-6, 0.1, 0.2, 0.3], [0, 0, 1e-9, 1, 0, 0]):
        q, p = se3_exp(np.asarray(V), 1.0)
        X = _exp_body_twist(np.asarray(V), 1.0)
        np.testing.assert_allclose(p, X.translation(), atol=1e-14)
        np.testing.assert_allclose(q, X.rotation().ToQuaternion().wxyz(), atol=1e-14)


def test_pose_estimator_correction():
    estimator = PoseEstimator(PERIOD, X_WP0, with_correction=True)
    context = estimator.CreateDefaultContext()
    V = np.array([0.1, 0.2, 0.3, 0.01, 0.02, 0.03])
    X_correction = pose_from_xyz_rxyz_deg([0.1, -0.1, 0.3], [5, -3, 20])
    estimator.V_P_P_input.FixValue(context, V)
    estimator.X_WP_correction_input.FixValue(context, X_correction)

    estimator.correction_valid_input.FixValue(context, [0.0])
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_allclose(
        estimator.X_WP_hat_output.Eval(context).GetAsMatrix4(),
        (X_WP0 @ _exp_body_twist(V, PERIOD)).GetAsMatrix4(),
        atol=1e-12,
    )
    estimator.correction_valid_input.FixValue(context, [1.0])
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_allclose(
        estimator.X_WP_hat_output.Eval(context).GetAsMatrix4(),
        X_correction.GetAsMatrix4(),
        atol=1e-12,
    )
    # Integration resumes from the correction.
    estimator.correction_valid_input.FixValue(context, [0.0])
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    np.testing.assert_allclose(
        estimator.X_WP_hat_output.Eval(context).GetAsMatrix4(),
        (X_correction @ _exp_body_twist(V, PERIOD)).GetAsMatrix4(),
        atol=1e-12,
    )


def test_pose_estimator_ports_and_feedthrough():
    plain = PoseEstimator(PERIOD, X_WP0)
    assert plain.num_input_ports() == 1
    assert plain.X_WP_correction_input is None
    assert not plain.HasAnyDirectFeedthrough()
    corrected = PoseEstimator(PERIOD, X_WP0, with_correction=True)
    assert [corrected.get_input_port(i).get_name() for i in range(3)] == [
        "V_P_P",
        "X_WP_correction",
        "correction_valid",
    ]
    assert not corrected.HasAnyDirectFeedthrough()
    sizes = {
        corrected.get_output_port(i).get_name(): corrected.get_output_port(i).size()
        for i in range(1, 3)
    }
    assert sizes == {"p_WP_hat": 3, "quat_WP_hat": 4}
    with pytest.raises(ConfigError, match="^period:"):
        PoseEstimator(-1.0, X_WP0)
    with pytest.raises(ConfigError, match="^X_WP0:"):
        PoseEstimator(PERIOD, [0, 0, 0])


# --- VisualServoLaw → Adjoint → CableJacobian (eq. 8) -------------------------


def test_diagram_gives_eq8():
    robot = load_robot()
    builder = DiagramBuilder()
    law = builder.AddNamedSystem(
        "VisualServoLaw", VisualServoLaw(PERIOD, LAMBDA, _s_star())
    )
    adjoint = builder.AddNamedSystem("Adjoint", Adjoint(X_PC))
    cable_jacobian = builder.AddNamedSystem("CableJacobian", CableJacobian(robot))
    builder.Connect(law.V_C_C_output, adjoint.V_C_C_input)
    builder.Connect(adjoint.V_P_P_output, cable_jacobian.V_P_P_input)
    for port in (
        law.features_input,
        law.depth_input,
        law.theta_u_CdC_input,
        law.visible_input,
        cable_jacobian.X_WP_hat_input,
    ):
        builder.ExportInput(port, port.get_name())
    builder.ExportOutput(cable_jacobian.cable_velocity_output, "cable_velocity")
    diagram = builder.Build()

    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("features").FixValue(context, s)
    diagram.GetInputPort("depth").FixValue(context, [Z])
    diagram.GetInputPort("theta_u_CdC").FixValue(context, tu)
    diagram.GetInputPort("visible").FixValue(context, [1.0])
    diagram.GetInputPort("X_WP_hat").FixValue(context, X_WP0)
    # The held law breaks the loop; only the estimated pose feeds through.
    out = diagram.GetOutputPort("cable_velocity").get_index()
    for name in ("features", "depth", "theta_u_CdC", "visible"):
        assert not diagram.HasDirectFeedthrough(
            diagram.GetInputPort(name).get_index(), out
        )
    assert diagram.HasDirectFeedthrough(
        diagram.GetInputPort("X_WP_hat").get_index(), out
    )
    simulator.AdvanceTo(0.5 * PERIOD)
    l_dot = diagram.GetOutputPort("cable_velocity").Eval(context)

    # eq. 8, all in the paper's order: l̇ = −λ Â Â_d L̂_s⁻¹ e.
    A_hat_paper = jacobian(robot, X_WP0) @ TWIST_SWAP
    L_s_hat = interaction_matrix(Rotation.from_rotvec(tu).as_matrix(), s[3], s[4], Z)
    e = s - _s_star()
    expected = (
        -LAMBDA * A_hat_paper @ adjoint_matrix(X_PC) @ np.linalg.solve(L_s_hat, e)
    )
    np.testing.assert_allclose(l_dot, expected, atol=1e-12)
    assert np.linalg.norm(expected) > 1e-3
