"""cdpr_drake.model.control's rotation formulas: the batch forms against the
one-sample forms, and the twist-order permutation as an index."""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from scipy.spatial.transform import Rotation

from cdpr_drake.model.control import (
    TWIST_SWAP,
    TWIST_SWAP_INDEX,
    rotation_from_quaternion_batch,
    rotation_from_theta_u,
    rotation_from_theta_u_batch,
    rotation_rows_from_quaternion,
    rotation_rows_from_theta_u,
)

EPS = np.finfo(float).eps


def _theta_u_stack(rng, n) -> np.ndarray:
    """n vectors θu (n, 3): small angles, angles near π and the rest."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = rng.uniform(0.0, np.pi, n)
    angles[0::4] = 10.0 ** rng.uniform(-9, -2, len(angles[0::4]))
    angles[1::4] = np.pi - 10.0 ** rng.uniform(-8, -1, len(angles[1::4]))
    return axes * angles[:, None]


def test_rotation_from_theta_u_batch_is_the_one_vector_forms():
    tu = _theta_u_stack(np.random.default_rng(3), 400)
    tu[0] = 0.0
    R = rotation_from_theta_u_batch(tu)
    assert R.shape == (400, 3, 3)
    np.testing.assert_array_equal(R[0], np.eye(3))
    for tu_k, R_k in zip(tu, R, strict=True):
        # numpy's sin and cos on arrays may round unlike math's, and BLAS's
        # [θu]×² unlike scalars: ulps of 1 + |sin θ| + (1 − cos θ).
        theta = np.linalg.norm(tu_k)
        atol = 8 * EPS * (1.0 + theta + 0.5 * theta * theta)
        scalar = rotation_rows_from_theta_u(*tu_k.tolist())
        np.testing.assert_allclose(R_k, scalar, rtol=0, atol=atol)
        np.testing.assert_allclose(R_k, rotation_from_theta_u(tu_k), rtol=0, atol=atol)


def test_rotation_from_quaternion_batch_is_the_one_quaternion_form():
    q = Rotation.random(300, random_state=4).as_quat(scalar_first=True)
    R = rotation_from_quaternion_batch(q)
    for q_k, R_k in zip(q, R, strict=True):
        # The same products and sums, element-wise: the same bits.
        np.testing.assert_array_equal(R_k, rotation_rows_from_quaternion(q_k.tolist()))
        drake = RotationMatrix(Quaternion(q_k / np.linalg.norm(q_k))).matrix()
        np.testing.assert_allclose(R_k, drake, rtol=0, atol=8 * EPS)
    np.testing.assert_array_equal(
        rotation_from_quaternion_batch([1, 0, 0, 0]), [np.eye(3)]
    )


def test_twist_swap_index_is_the_swap_matrix():
    M = np.random.default_rng(5).normal(size=(4, 8, 6))
    np.testing.assert_array_equal(M[..., TWIST_SWAP_INDEX], M @ TWIST_SWAP)
    V = np.arange(6.0)
    np.testing.assert_array_equal(V[list(TWIST_SWAP_INDEX)], [3, 4, 5, 0, 1, 2])
