"""Tests of cdpr_drake.stability: the criterion Π of eq. 10."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.model.control import TWIST_SWAP, adjoint_matrix
from cdpr_drake.model.features import (
    features_from_pose,
    interaction_matrix,
    paper_twist,
)
from cdpr_drake.model.kinematics import jacobian, pose_from_xyz_rxyz_deg
from cdpr_drake.model.stability import stability_matrix, stability_min_eig, taut_cables
from cdpr_drake.systems.control import Adjoint, CableJacobian, VisualServoLaw

X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CdT = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
X_PC = RigidTransform(RotationMatrix.MakeXRotation(np.pi - 0.1), [0.03, -0.02, -0.05])
# Estimation errors of the order the paper reports: a few cm and degrees.
X_WP_hat = X_WP0 @ pose_from_xyz_rxyz_deg([0.01, -0.02, 0.01], [1.5, -1.0, 2.0])
X_PC_hat = X_PC @ pose_from_xyz_rxyz_deg([0.003, 0.002, -0.002], [1.0, 0.5, -1.0])


def _L_s(X_CT, depth_scale=1.0):
    s, Z, _ = features_from_pose(X_CT, X_CdT)
    R_CdC = (X_CdT @ X_CT.inverse()).rotation()
    return interaction_matrix(R_CdC, s[3], s[4], depth_scale * Z)


def _ideal(robot):
    A = jacobian(robot, X_WP0)
    return dict(
        L_s=_L_s(X_CT0),
        A_d=adjoint_matrix(X_PC),
        A=A,
        A_hat=A,
        A_d_hat=adjoint_matrix(X_PC),
        L_s_hat=_L_s(X_CT0),
    )


def test_perfect_estimates_give_identity(robot):
    Pi = stability_matrix(**_ideal(robot))
    np.testing.assert_allclose(Pi, np.eye(6), atol=1e-9)
    assert stability_min_eig(Pi) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("slack", [[0], [0, 1], [4, 5]])
def test_up_to_two_slack_cables_keep_identity_with_perfect_estimates(robot, slack):
    """m − 6 = 2 cables may go slack: the six or more left still span the
    twists, so A⁺ Â = I."""
    taut = np.ones(8, bool)
    taut[slack] = False
    Pi = stability_matrix(**_ideal(robot), taut=taut)
    np.testing.assert_allclose(Pi, np.eye(6), atol=1e-9)


def test_three_slack_cables_lose_the_criterion(robot):
    """Sec. III: with more than two of eight cables slack rank(A) < 6, so
    rank(Π) < 6 and Π > 0 cannot hold."""
    args = _ideal(robot)
    taut = np.ones(8, bool)
    taut[[0, 1, 4]] = False
    assert np.linalg.matrix_rank(args["A"][taut]) == 5
    Pi = stability_matrix(**args, taut=taut)
    assert np.linalg.matrix_rank(Pi, tol=1e-9) == 5
    # With perfect estimates Π = M (A⁺ A) M⁻¹ is similar to a projection of
    # rank 5: eigenvalues 0 and 1 (×5). Π is not symmetric, so the smallest
    # eigenvalue of its symmetric part is only bounded by 0 (xᵀ Π x = 0 on the
    # null vector); here it is well below.
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(Pi).real), [0, 1, 1, 1, 1, 1], atol=1e-9
    )
    assert stability_min_eig(Pi) <= 1e-9


def test_small_estimation_errors_keep_it_positive(robot):
    Pi = stability_matrix(
        L_s=_L_s(X_CT0),
        A_d=adjoint_matrix(X_PC),
        A=jacobian(robot, X_WP0),
        A_hat=jacobian(robot, X_WP_hat),
        A_d_hat=adjoint_matrix(X_PC_hat),
        L_s_hat=_L_s(X_CT0, depth_scale=1.1),
    )
    assert not np.allclose(Pi, np.eye(6), atol=1e-3)
    assert 0.0 < stability_min_eig(Pi) < 1.0


def test_pi_is_the_closed_loop_of_the_systems(robot):
    """ė = −λ Π e (eq. 9), with l̇ from VisualServoLaw → Adjoint →
    CableJacobian (Drake order on every port) and the "true" robot moving by
    V_P = A⁺ l̇ over its taut cables. This checks the order conventions of
    stability_matrix against the systems'."""
    lam = 0.6
    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    s_star = features_from_pose(X_CdT, X_CdT)[0]
    Z_hat = 1.1 * Z

    law = VisualServoLaw(0.04, lam, s_star)
    ctx = law.CreateDefaultContext()
    law.features_input.FixValue(ctx, s)
    law.depth_input.FixValue(ctx, [Z_hat])
    law.theta_u_CdC_input.FixValue(ctx, tu)
    law.visible_input.FixValue(ctx, [1.0])
    ctx.SetDiscreteState(law.EvalUniquePeriodicDiscreteUpdate(ctx))
    adjoint = Adjoint(X_PC_hat)
    ctx_a = adjoint.CreateDefaultContext()
    adjoint.V_C_C_input.FixValue(ctx_a, law.V_C_C_output.Eval(ctx))
    jac = CableJacobian(robot)
    ctx_j = jac.CreateDefaultContext()
    jac.V_P_P_input.FixValue(ctx_j, adjoint.V_P_P_output.Eval(ctx_a))
    jac.X_WP_hat_input.FixValue(ctx_j, X_WP_hat)
    l_dot = jac.cable_velocity_output.Eval(ctx_j)

    taut = np.ones(8, bool)
    taut[[1, 4]] = False
    A = jacobian(robot, X_WP0)
    V_P_true = np.linalg.pinv(A[taut]) @ l_dot[taut]  # [ω; v] in P
    A_d_drake = TWIST_SWAP @ adjoint_matrix(X_PC) @ TWIST_SWAP
    V_C_true = np.linalg.solve(A_d_drake, V_P_true)
    e_dot = _L_s(X_CT0) @ paper_twist(V_C_true)

    Pi = stability_matrix(
        L_s=_L_s(X_CT0),
        A_d=adjoint_matrix(X_PC),
        A=A,
        A_hat=jacobian(robot, X_WP_hat),
        A_d_hat=adjoint_matrix(X_PC_hat),
        L_s_hat=_L_s(X_CT0, depth_scale=1.1),
        taut=taut,
    )
    np.testing.assert_allclose(e_dot, -lam * Pi @ (s - s_star), atol=1e-12)


def test_taut_cables():
    np.testing.assert_array_equal(
        taut_cables([0.5, 1.0, 3.0, np.nan, -np.inf, np.inf], 1.0),
        [False, True, True, False, False, False],
    )


def test_min_eig_of_a_non_symmetric_matrix():
    # A rotation by 60°: eigenvalues e^{±iπ/3}, symmetric part cos 60° I.
    c, s = np.cos(np.pi / 3), np.sin(np.pi / 3)
    Pi = np.eye(6)
    Pi[:2, :2] = [[c, -s], [s, c]]
    assert stability_min_eig(Pi) == pytest.approx(0.5)
    assert stability_min_eig(-np.eye(6)) == -1.0
