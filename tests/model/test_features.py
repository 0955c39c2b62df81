"""Tests of cdpr_drake.model.features: θu, the features, L_s and its
inverse, and their batch forms against the one-sample forms."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from cdpr_drake.model.features import (
    L_omega,
    drake_twist,
    features_from_pose,
    interaction_matrix,
    interaction_matrix_batch,
    interaction_matrix_inverse,
    interaction_matrix_scalar,
    paper_twist,
    skew,
    theta_u,
    theta_u_batch,
)
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg

# The paper's initial and desired tag poses in the camera (docs/notes.md, section 4).
X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CdT = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
EPS = np.finfo(float).eps


def rotation_stack(rng, n) -> np.ndarray:
    """n rotations (n, 3, 3): small angles, angles near π and the rest."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = rng.uniform(0.0, np.pi, n)
    angles[0::4] = 10.0 ** rng.uniform(-9, -2, len(angles[0::4]))
    angles[1::4] = np.pi - 10.0 ** rng.uniform(-8, -1, len(angles[1::4]))
    return Rotation.from_rotvec(axes * angles[:, None]).as_matrix()


def _exp_twist(V_paper) -> RigidTransform:
    """exp of the twist [v; ω] (paper order) as a pose."""
    v, w = V_paper[:3], V_paper[3:]
    T = np.zeros((4, 4))
    T[:3, :3] = skew(w)
    T[:3, 3] = v
    return RigidTransform(expm(T))


@pytest.mark.parametrize(
    "rotvec",
    [
        [0.0, 0.0, 0.0],
        [1e-9, -2e-9, 3e-10],
        [1e-5, 2e-5, -1e-5],
        [0.3, -0.2, 0.9],
        [0.0, 0.0, np.pi],
        np.pi * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0),
        (np.pi - 1e-7)
        * np.array([0.2, -0.6, 0.77])
        / np.linalg.norm([0.2, -0.6, 0.77]),
        [2.0, -1.0, 0.5],
    ],
)
def test_theta_u_matches_scipy(rotvec):
    R = Rotation.from_rotvec(rotvec).as_matrix()
    tu = theta_u(R)
    # θu and −θu are the same rotation at θ = π.
    if abs(np.linalg.norm(rotvec) - np.pi) < 1e-6 and np.dot(tu, rotvec) < 0:
        tu = -tu
    np.testing.assert_allclose(tu, rotvec, atol=1e-9)
    np.testing.assert_allclose(theta_u(RotationMatrix(R)), theta_u(R), atol=1e-15)
    np.testing.assert_allclose(
        Rotation.from_rotvec(theta_u(R)).as_matrix(), R, atol=1e-12
    )


def test_features_of_the_paper_poses():
    s, Z, tu = features_from_pose(X_CT0, X_CdT)
    p_CT = X_CT0.translation()
    assert Z == pytest.approx(0.26)
    np.testing.assert_allclose(s[3:5], p_CT[:2] / p_CT[2])
    assert s[5] == tu[2]
    X_CdC = X_CdT @ X_CT0.inverse()
    np.testing.assert_allclose(s[:3], X_CdC.translation())
    # At the goal the 3D features vanish.
    s_star, _, tu_star = features_from_pose(X_CdT, X_CdT)
    np.testing.assert_allclose(s_star[:3], 0.0, atol=1e-15)
    np.testing.assert_allclose(tu_star, 0.0, atol=1e-15)


@pytest.mark.parametrize("k", range(6))
def test_interaction_matrix_by_finite_differences(k):
    """Acceptance test of the features: move the camera by a small twist [v; ω] in
    C (X_CC' = exp(h V)), recompute s, compare (s(h) − s(−h)) / 2h with L_s V."""
    rng = np.random.default_rng(k)
    if k == 0:
        X_CT = X_CT0
    elif k == 1:
        X_CT = X_CdT  # θ = 0 at the goal
    else:
        X_CT = RigidTransform(
            RotationMatrix(Rotation.from_rotvec(rng.normal(size=3)).as_matrix()),
            [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.2, 0.5)],
        )
    s0, Z, _ = features_from_pose(X_CT, X_CdT)
    R_CdC = (X_CdT @ X_CT.inverse()).rotation()
    L = interaction_matrix(R_CdC, s0[3], s0[4], Z)
    h = 1e-6
    for j in range(6):
        V = np.zeros(6)
        V[j] = 1.0
        s_plus = features_from_pose(_exp_twist(h * V).inverse() @ X_CT, X_CdT)[0]
        s_minus = features_from_pose(_exp_twist(-h * V).inverse() @ X_CT, X_CdT)[0]
        np.testing.assert_allclose(
            (s_plus - s_minus) / (2 * h), L[:, j], atol=1e-6, err_msg=f"column {j}"
        )


def test_L_omega_full_matrix_by_finite_differences():
    """All three rows of L_ω (only the third is in L_s): d θu(R exp(h[ω]×))/dh."""
    R = Rotation.from_rotvec([0.4, -1.1, 2.0]).as_matrix()
    h = 1e-6
    J = np.column_stack(
        [
            (theta_u(R @ expm(skew(h * e))) - theta_u(R @ expm(skew(-h * e)))) / (2 * h)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(J, L_omega(R), atol=1e-6)
    np.testing.assert_allclose(L_omega(np.eye(3)), np.eye(3))


@pytest.mark.parametrize("seed", range(5))
def test_closed_form_inverse(seed):
    rng = np.random.default_rng(seed)
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    x, y = rng.uniform(-0.5, 0.5, size=2)
    Z = rng.uniform(0.2, 0.5)
    L_inv = interaction_matrix_inverse(R, x, y, Z)
    np.testing.assert_allclose(
        L_inv, np.linalg.inv(interaction_matrix(R, x, y, Z)), rtol=1e-10, atol=1e-10
    )


def test_theta_u_batch_is_theta_u_on_a_stack():
    R = rotation_stack(np.random.default_rng(0), 400)
    R[0] = np.eye(3)
    tu = theta_u_batch(R)
    np.testing.assert_array_equal(tu[0], 0.0)
    for R_k, tu_k in zip(R, tu, strict=True):
        ref = theta_u(R_k)
        # Same branches; numpy's arctan2 on arrays may round unlike math.atan2.
        atol = 8 * EPS * np.linalg.norm(ref)
        np.testing.assert_allclose(tu_k, ref, rtol=0, atol=atol)


def test_interaction_matrix_batch_is_interaction_matrix_on_a_stack():
    rng = np.random.default_rng(1)
    R = rotation_stack(rng, 300)
    tu = np.array([theta_u(R_k) for R_k in R])
    x, y = rng.uniform(-0.6, 0.6, (2, 300))
    Z = rng.uniform(0.1, 1.0, 300)
    L = interaction_matrix_batch(R, tu, x, y, Z)
    for k in range(300):
        ref = interaction_matrix(R[k], x[k], y[k], Z[k])
        np.testing.assert_array_equal(L[k, 0:5], ref[0:5])
        # Row 6, L_ω's: numpy's tan and BLAS's [θu]×² round their own way.
        atol = 8 * EPS * np.abs(ref[5]).max()
        np.testing.assert_allclose(L[k, 5], ref[5], rtol=0, atol=atol)
        scalar = interaction_matrix_scalar(R[k].tolist(), tu[k], x[k], y[k], Z[k])
        np.testing.assert_allclose(L[k], scalar, rtol=0, atol=atol)
    # Z = 0: inf and NaN, no error.
    L0 = interaction_matrix_batch(R[:1], tu[:1], x[:1], y[:1], np.zeros(1))
    assert np.isinf(L0[0, 3, 0]) and np.isfinite(L0[0, 5]).all()


def test_twist_order_conversion():
    V = np.arange(6.0)
    np.testing.assert_array_equal(paper_twist(V), [3, 4, 5, 0, 1, 2])
    np.testing.assert_array_equal(drake_twist(paper_twist(V)), V)
