"""Kinematics and statics against independent computations: finite
differences, Drake's own algebra and a linear solve; the Jacobian's batch
form against the one-pose forms."""

from types import SimpleNamespace

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from scipy.spatial.transform import Rotation

from cdpr_drake.model.kinematics import (
    cable_lengths,
    cable_vectors,
    gravity_wrench,
    jacobian,
    jacobian_batch,
    jacobian_scalar,
    pose_from_xyz_rxyz_deg,
    pretensioned_lengths,
    static_tensions,
    unstretched_lengths,
    wrench_matrix,
    xyz_rxyz_deg_from_pose,
)

X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])


def test_visp_rxyz_convention():
    a, b, c = np.radians([-18, 10, 4])
    Rx = RotationMatrix.MakeXRotation(a).matrix()
    Ry = RotationMatrix.MakeYRotation(b).matrix()
    Rz = RotationMatrix.MakeZRotation(c).matrix()
    np.testing.assert_allclose(X_WP0.rotation().matrix(), Rx @ Ry @ Rz)
    # Not Drake's roll-pitch-yaw, which is Rz Ry Rx.
    rpy = RollPitchYaw(a, b, c).ToRotationMatrix().matrix()
    assert not np.allclose(rpy, Rx @ Ry @ Rz, atol=1e-3)
    xyz, angles = xyz_rxyz_deg_from_pose(X_WP0)
    np.testing.assert_allclose(angles, [-18, 10, 4])
    np.testing.assert_allclose(xyz, [0.202, 0.118, 0.268])


def test_cable_vectors(robot):
    p_AB, d, u, p_PB_W = cable_vectors(robot, X_WP0)
    p_WB = X_WP0.multiply(robot.p_PB.T).T
    np.testing.assert_allclose(p_AB, p_WB - robot.p_WA)
    np.testing.assert_allclose(d, np.linalg.norm(p_WB - robot.p_WA, axis=1))
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    np.testing.assert_allclose(p_PB_W, p_WB - X_WP0.translation())


def test_jacobian_matches_finite_differences_of_lengths(robot):
    """l̇ = A V_WP_P, V in P, [ω; v]: move the pose by a small twist in P."""
    A = jacobian(robot, X_WP0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        V_P = rng.normal(size=6)
        h = 1e-6
        # A body-frame twist: X(h) = X0 · exp(h V_P), to first order.
        dR = RotationMatrix(Rotation.from_rotvec(h * V_P[:3]).as_matrix())
        dX = RigidTransform(dR, h * V_P[3:])
        Xp = X_WP0.multiply(dX)
        dR_m = RotationMatrix(Rotation.from_rotvec(-h * V_P[:3]).as_matrix())
        Xm = X_WP0.multiply(RigidTransform(dR_m, -h * V_P[3:]))
        fd = (cable_lengths(robot, Xp) - cable_lengths(robot, Xm)) / (2 * h)
        np.testing.assert_allclose(A @ V_P, fd, atol=1e-7)


def test_wrench_matrix_is_minus_jacobian_transpose(robot):
    """Virtual work: a pulling tension τ does −τ l̇ of work, so W = −Aᵀ once
    the twist and wrench are in the same frame."""
    A_P = jacobian(robot, X_WP0)
    R = X_WP0.rotation().matrix()
    W_W = wrench_matrix(robot, X_WP0)
    blockdiag = np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    np.testing.assert_allclose(W_W, -blockdiag @ A_P.T, atol=1e-12)
    # And against Drake: a twist V_P moves B_i at v_WB = v + ω × r.
    V_W = SpatialVelocity(w=R @ [0.1, 0.2, -0.3], v=R @ [0.3, -0.1, 0.2])
    _, _, u, p_PB_W = cable_vectors(robot, X_WP0)
    l_dot = [u[i] @ V_W.Shift(p_PB_W[i]).translational() for i in range(8)]
    V_P = np.concatenate([R.T @ V_W.rotational(), R.T @ V_W.translational()])
    np.testing.assert_allclose(A_P @ V_P, l_dot, atol=1e-12)


def test_static_tensions_balance_gravity(robot):
    tau = static_tensions(robot, X_WP0, tau_min=1.0)
    assert np.all(tau >= 1.0 - 1e-9)
    residual = wrench_matrix(robot, X_WP0) @ tau + gravity_wrench(robot, X_WP0)
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)
    # Six cables: the tensions are unique, a linear solve.
    six = static_tensions(robot, X_WP0, cables=range(2, 8))
    W = wrench_matrix(robot, X_WP0)[:, 2:]
    np.testing.assert_allclose(
        six[2:], np.linalg.solve(W, -gravity_wrench(robot, X_WP0)), atol=1e-9
    )
    assert static_tensions(robot, X_WP0, tau_min=50.0) is None


def test_unstretched_lengths_invert_the_cable_law(robot):
    l, tau = pretensioned_lengths(robot, X_WP0)
    d = cable_lengths(robot, X_WP0)
    np.testing.assert_allclose(robot.EA / l * (d - l), tau, rtol=1e-12)
    np.testing.assert_allclose(unstretched_lengths(robot, X_WP0, 0 * tau), d)


def test_jacobian_batch_is_jacobian_at_each_pose(robot):
    rng = np.random.default_rng(2)
    R_WP = Rotation.from_rotvec(rng.normal(0.0, 0.5, (200, 3))).as_matrix()
    p_WP = X_WP0.translation() + rng.uniform(-0.2, 0.2, (200, 3))
    A = jacobian_batch(robot, R_WP, p_WP)
    assert A.shape == (200, robot.num_cables, 6)
    for k in range(200):
        X_WP = RigidTransform(RotationMatrix(R_WP[k]), p_WP[k])
        # Stacked matmuls against BLAS's 3×3 products (jacobian) and Python
        # floats (jacobian_scalar): a few ulps of the unit vectors.
        atol = 8 * np.finfo(float).eps
        np.testing.assert_allclose(A[k], jacobian(robot, X_WP), rtol=0, atol=atol)
        np.testing.assert_allclose(
            A[k], jacobian_scalar(robot, X_WP), rtol=0, atol=atol
        )
    # A cable of zero length: a row of NaN, as jacobian_scalar, the others kept.
    p_WA = robot.p_WA.copy()
    p_WA[0] = robot.p_PB[0]  # B_1 on A_1 at the identity pose
    zero = SimpleNamespace(p_WA=p_WA, p_PB=robot.p_PB)
    A0 = jacobian_batch(zero, np.eye(3)[None], np.zeros((1, 3)))[0]
    assert np.isnan(A0[0]).all() and np.isfinite(A0[1:]).all()
    np.testing.assert_array_equal(A0, jacobian_scalar(zero, RigidTransform()))
