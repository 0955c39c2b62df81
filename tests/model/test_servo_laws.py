"""Tests of the IBVS and PBVS features of cdpr_drake.model.features and of
their Π in cdpr_drake.model.stability: each interaction matrix against a
finite difference of its features along each camera twist direction (as
test_features.py holds the 2½D L_s), the batch forms against the one-sample
forms, and Π at the truth."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from cdpr_drake.model.camera import project_tag_corners
from cdpr_drake.model.control import rotation_from_theta_u
from cdpr_drake.model.features import (
    corner_features,
    ibvs_interaction_matrix,
    ibvs_interaction_matrix_batch,
    normalised_points,
    pbvs_features,
    pbvs_interaction_matrix,
    pbvs_interaction_matrix_batch,
    point_interaction_matrix,
    skew,
    theta_u,
    theta_u_batch,
)
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.stability import stability_batch
from cdpr_drake.model.tag import tag_corners_T

# The paper's initial and desired tag poses in the camera (docs/notes.md, section 4).
X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CdT = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
P_TQ = tag_corners_T(0.08)
K = np.array([[400.0, 0.0, 319.5], [0.0, 400.0, 239.5], [0.0, 0.0, 1.0]])


def _exp_twist(V_paper) -> RigidTransform:
    """exp of the twist [v; ω] (paper order) as a pose."""
    T = np.zeros((4, 4))
    T[:3, :3] = skew(V_paper[3:])
    T[:3, 3] = V_paper[:3]
    return RigidTransform(expm(T))


def _poses(seed):
    """X_CT0, the goal (θ = 0) and a random pose in front of the camera."""
    rng = np.random.default_rng(seed)
    random = RigidTransform(
        RotationMatrix(Rotation.from_rotvec(rng.normal(size=3)).as_matrix()),
        [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.3, 0.5)],
    )
    return [X_CT0, X_CdT, random]


def _finite_difference(features, X_CT, h=1e-6) -> np.ndarray:
    """d features / d[v; ω] by central differences: the camera moved by
    exp(±h V) in C, so X_C'T = exp(±h V)⁻¹ X_CT."""
    columns = []
    for j in range(6):
        V = np.zeros(6)
        V[j] = h
        plus = features(_exp_twist(V).inverse() @ X_CT)
        minus = features(_exp_twist(-V).inverse() @ X_CT)
        columns.append((plus - minus) / (2 * h))
    return np.array(columns).T


@pytest.mark.parametrize("k", range(3))
def test_ibvs_interaction_matrix_by_finite_differences(k):
    X_CT = _poses(k)[k]
    s, Z = corner_features(X_CT, P_TQ)
    L = ibvs_interaction_matrix(s, Z)
    assert L.shape == (8, 6)
    D = _finite_difference(lambda X: corner_features(X, P_TQ)[0], X_CT)
    np.testing.assert_allclose(D, L, atol=1e-6)


@pytest.mark.parametrize("k", range(3))
def test_pbvs_interaction_matrix_by_finite_differences(k):
    X_CT = _poses(k)[k]
    R_CdC = (X_CdT @ X_CT.inverse()).rotation()
    L = pbvs_interaction_matrix(R_CdC)
    D = _finite_difference(lambda X: pbvs_features(X, X_CdT), X_CT)
    np.testing.assert_allclose(D, L, atol=1e-6)


def test_the_point_matrix_is_rows_4_and_5_of_the_2_5d_one():
    from cdpr_drake.model.features import interaction_matrix

    L = interaction_matrix(np.eye(3), 0.3, -0.2, 0.7)
    np.testing.assert_array_equal(point_interaction_matrix(0.3, -0.2, 0.7), L[3:5])


def test_corners_from_pixels_and_from_the_pose_agree():
    """normalised_points(K-projected corners) gives corner_features's x, y,
    in the same (ArUco's) order, and the depths are the corners' z in C."""
    uv, p_CQ = project_tag_corners(X_CT0, K, 0.08)
    s, Z = corner_features(X_CT0, P_TQ)
    np.testing.assert_allclose(normalised_points(uv, K), s, atol=1e-14)
    np.testing.assert_allclose(Z, p_CQ[:, 2], atol=1e-15)
    np.testing.assert_allclose(s.reshape(4, 2), p_CQ[:, :2] / p_CQ[:, 2:], atol=1e-15)
    # A skewed K: x = (u − c_x − K₀₁ y) / f_x.
    K_skew = K.copy()
    K_skew[0, 1] = 3.0
    uv = (K_skew @ p_CQ.T).T
    uv = uv[:, :2] / uv[:, 2:]
    np.testing.assert_allclose(normalised_points(uv, K_skew), s, atol=1e-14)


def test_pbvs_features_are_zero_at_the_goal_and_its_twist_is_l_inverse_e():
    np.testing.assert_allclose(pbvs_features(X_CdT, X_CdT), np.zeros(6), atol=1e-15)
    e = pbvs_features(X_CT0, X_CdT)
    R_CdC = (X_CdT @ X_CT0.inverse()).rotation().matrix()
    v_c = np.linalg.solve(pbvs_interaction_matrix(R_CdC), e)
    # The closed form of the PbvsLaw: L⁻¹ e = [R_CdCᵀ p_CdC; θu].
    np.testing.assert_allclose(v_c[:3], R_CdC.T @ e[:3], atol=1e-14)
    np.testing.assert_allclose(v_c[3:], e[3:], atol=1e-14)


def test_batch_forms_are_the_one_sample_forms():
    rng = np.random.default_rng(3)
    poses = [
        RigidTransform(
            RotationMatrix(Rotation.from_rotvec(rng.normal(size=3)).as_matrix()),
            [*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.2, 0.5)],
        )
        for _ in range(20)
    ] + [X_CdT]
    s = np.array([corner_features(X, P_TQ)[0] for X in poses])
    Z = np.array([corner_features(X, P_TQ)[1] for X in poses])
    L = ibvs_interaction_matrix_batch(s, Z)
    for k in range(len(poses)):
        np.testing.assert_allclose(
            L[k], ibvs_interaction_matrix(s[k], Z[k]), rtol=1e-15, atol=1e-15
        )
    R = np.array([(X_CdT @ X.inverse()).rotation().matrix() for X in poses])
    L = pbvs_interaction_matrix_batch(R, theta_u_batch(R))
    for k in range(len(poses)):
        np.testing.assert_allclose(
            L[k], pbvs_interaction_matrix(R[k]), rtol=1e-13, atol=1e-15
        )


# --- Π of the other laws ---------------------------------------------------------


def _signals_at(X_WP, X_PC, X_WT, robot):
    """One sample of logs where the estimate and the measurements are exact."""
    X_CT = (X_WP @ X_PC).inverse() @ X_WT
    s_ibvs, Z_ibvs = corner_features(X_CT, P_TQ)
    s_pbvs = pbvs_features(X_CT, X_CdT)
    q = X_WP.rotation().ToQuaternion().wxyz()
    return {
        "p_WP": X_WP.translation()[None],
        "quat_WP": q[None],
        "p_WP_hat": X_WP.translation()[None],
        "quat_WP_hat": q[None],
        "features": np.zeros((1, 6)),  # unused by these laws' Π
        "depth": np.ones(1),
        "theta_u_CdC": s_pbvs[3:][None],
        "features_ibvs": s_ibvs[None],
        "corner_depths": Z_ibvs[None],
        "tension_measured": np.full((1, robot.num_cables), 10.0),
    }


@pytest.mark.parametrize("law", ["ibvs", "pbvs"])
def test_pi_is_the_identity_at_the_truth(law):
    """With the model exact and the features measured without error, Π is
    L L⁻¹ = I for PBVS and L̂⁺ L = I for IBVS with L̂ at the current
    features: its smallest eigenvalue is 1."""
    robot = load_robot("acrobot")
    X_PC = pose_from_xyz_rxyz_deg([0.0, 0.0, -0.05], [180.0, 0.0, 0.0])
    X_WP = pose_from_xyz_rxyz_deg([0.05, 0.02, 0.3], [-10.0, 8.0, 3.0])
    X_WT = X_WP @ X_PC @ X_CT0
    signals = _signals_at(X_WP, X_PC, X_WT, robot)
    kw = dict(law=law, p_TQ=P_TQ, ibvs_interaction="current")
    args = (robot, robot, X_PC, X_PC, X_WT, X_CdT, 1.0, signals)
    min_eig, n_taut = stability_batch(*args, **kw)
    np.testing.assert_allclose(min_eig, [1.0], atol=1e-9)
    assert n_taut.tolist() == [robot.num_cables]


def test_ibvs_pi_with_the_goal_s_matrix_is_l_star_plus_l():
    """ibvs_interaction "desired": Π = L*⁺ L, not the identity away from the
    goal; its smallest eigenvalue is that of L*⁺ L's symmetric part."""
    robot = load_robot("acrobot")
    X_PC = pose_from_xyz_rxyz_deg([0.0, 0.0, -0.05], [180.0, 0.0, 0.0])
    X_WP = pose_from_xyz_rxyz_deg([0.05, 0.02, 0.3], [-10.0, 8.0, 3.0])
    X_WT = X_WP @ X_PC @ X_CT0
    signals = _signals_at(X_WP, X_PC, X_WT, robot)
    args = (robot, robot, X_PC, X_PC, X_WT, X_CdT, 1.0, signals)
    min_eig, _ = stability_batch(
        *args, law="ibvs", p_TQ=P_TQ, ibvs_interaction="desired"
    )
    L = ibvs_interaction_matrix(*corner_features(X_CT0, P_TQ))
    L_star = ibvs_interaction_matrix(*corner_features(X_CdT, P_TQ))
    Pi = np.linalg.pinv(L_star) @ L
    expected = np.linalg.eigvalsh(0.5 * (Pi + Pi.T))[0]
    np.testing.assert_allclose(min_eig, [expected], rtol=1e-8)


def test_pbvs_pi_follows_a_camera_mount_error():
    """PBVS's Π with a wrong nominal mount: eq. 10 with PBVS's L, written
    out here from its factors (A⁺ Â = I for an exact robot)."""
    from cdpr_drake.model.control import adjoint_matrix

    robot = load_robot("acrobot")
    X_PC = pose_from_xyz_rxyz_deg([0.0, 0.0, -0.05], [180.0, 0.0, 0.0])
    X_PC_hat = X_PC @ pose_from_xyz_rxyz_deg([0.01, -0.005, 0.0], [3.0, -2.0, 1.0])
    X_WP = pose_from_xyz_rxyz_deg([0.05, 0.02, 0.3], [-10.0, 8.0, 3.0])
    X_WT = X_WP @ X_PC @ X_CT0
    signals = _signals_at(X_WP, X_PC, X_WT, robot)
    args = (robot, robot, X_PC, X_PC_hat, X_WT, X_CdT, 1.0, signals)
    min_eig, _ = stability_batch(*args, law="pbvs")
    R_CdC = (X_CdT @ X_CT0.inverse()).rotation().matrix()
    L = pbvs_interaction_matrix(R_CdC)
    R_hat = rotation_from_theta_u(theta_u(R_CdC))
    L_hat = pbvs_interaction_matrix(R_hat)
    Pi = (
        L
        @ np.linalg.inv(adjoint_matrix(X_PC))
        @ adjoint_matrix(X_PC_hat)
        @ np.linalg.inv(L_hat)
    )
    expected = np.linalg.eigvalsh(0.5 * (Pi + Pi.T))[0]
    assert expected < 0.999  # the mount error shows
    np.testing.assert_allclose(min_eig, [expected], rtol=1e-8)


def test_an_unknown_law_is_refused():
    robot = load_robot("acrobot")
    X_PC = pose_from_xyz_rxyz_deg([0.0, 0.0, -0.05], [180.0, 0.0, 0.0])
    X_WP = pose_from_xyz_rxyz_deg([0.05, 0.02, 0.3], [-10.0, 8.0, 3.0])
    X_WT = X_WP @ X_PC @ X_CT0
    signals = _signals_at(X_WP, X_PC, X_WT, robot)
    args = (robot, robot, X_PC, X_PC, X_WT, X_CdT, 1.0, signals)
    with pytest.raises(ValueError, match="law"):
        stability_batch(*args, law="vs")
    with pytest.raises(ValueError, match="p_TQ"):
        stability_batch(*args, law="ibvs")
