"""The controller's math: the two twist orders, the adjoint of eq. 4, the SE(3)
exponential the pose estimator integrates, rotations from θu and from unit
quaternions, and the adaptive gain of the VS law.

The rotations come in up to three forms side by side: numpy
(rotation_from_theta_u, the servo law), scalar on Python floats
(rotation_rows_from_theta_u, rotation_rows_from_quaternion) and batch on
stacks of N samples (rotation_from_theta_u_batch,
rotation_from_quaternion_batch)."""

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from cdpr_drake.common.errors import ConfigError, positive_number
from cdpr_drake.model.features import I3, skew

# The permutation between the two twist orders: [v; ω] = TWIST_SWAP [ω; v] and
# back (it is its own inverse). A matrix M_paper acting on [v; ω] equals
# M_drake @ TWIST_SWAP, where M_drake acts on [ω; v]; a map between twists
# converts as M_drake = TWIST_SWAP @ M_paper @ TWIST_SWAP.
TWIST_SWAP = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])
# The same permutation as an index, M[..., TWIST_SWAP_INDEX] = M @ TWIST_SWAP:
# the entries moved, not multiplied (so NaN stays in its column).
TWIST_SWAP_INDEX = (3, 4, 5, 0, 1, 2)


def rigid_transform(value, field: str) -> RigidTransform:
    if not isinstance(value, RigidTransform):
        raise ConfigError(
            f"{field}: expected a RigidTransform, got {type(value).__name__}"
        )
    return value


def rotation_from_theta_u(tu) -> np.ndarray:
    """R = exp([θu]×) by Rodrigues' formula (the inverse of features.theta_u):
    R = I + sin θ [u]× + (1 − cos θ) [u]×², series near θ = 0."""
    tu = np.asarray(tu, dtype=float)
    th = math.sqrt(float(tu @ tu))
    S = skew(tu)
    if th < 1e-6:
        a, b = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    return I3 + a * S + b * (S @ S)  # I3: np.eye(3) made once


def rotation_rows_from_theta_u(x: float, y: float, z: float) -> list:
    """rotation_from_theta_u's entries, by scalar arithmetic ([θu]×² =
    θu θuᵀ − θ² I written out), for the StabilityMonitor: equal to
    rotation_from_theta_u to ~1e-16 but not bit for bit (BLAS rounds its
    [θu]×² its own way), so the servo law keeps rotation_from_theta_u."""
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-6:
        a, b = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
    return [
        [1.0 + b * (-z * z - y * y), -a * z + b * (y * x), a * y + b * (z * x)],
        [a * z + b * (x * y), 1.0 + b * (-z * z - x * x), -a * x + b * (z * y)],
        [-a * y + b * (x * z), a * x + b * (y * z), 1.0 + b * (-y * y - x * x)],
    ]


def rotation_from_theta_u_batch(tu) -> np.ndarray:
    """(N, 3, 3) exp([θu]×) of a stack of vectors (N, 3), with
    rotation_rows_from_theta_u's arithmetic on arrays."""
    x, y, z = np.asarray(tu, dtype=float).reshape(-1, 3).T
    th = np.sqrt(x * x + y * y + z * z)
    small = th < 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(small, 1.0 - th * th / 6.0, np.sin(th) / th)
        b = np.where(small, 0.5 - th * th / 24.0, (1.0 - np.cos(th)) / (th * th))
    rows = [
        [1.0 + b * (-z * z - y * y), -a * z + b * (y * x), a * y + b * (z * x)],
        [a * z + b * (x * y), 1.0 + b * (-z * z - x * x), -a * x + b * (z * y)],
        [-a * y + b * (x * z), a * x + b * (y * z), 1.0 + b * (-y * y - x * x)],
    ]
    return np.array(rows).transpose(2, 0, 1)


def adjoint_matrix(X_PC: RigidTransform) -> np.ndarray:
    """A_d of eq. 4, in the paper's order: [v_P; ω_P] = A_d [v_C; ω_C]."""
    R_PC = X_PC.rotation().matrix()
    p_PC = X_PC.translation()
    return np.block([[R_PC, skew(p_PC) @ R_PC], [np.zeros((3, 3)), R_PC]])  # eq. 4


@dataclasses.dataclass
class AdaptiveGain:
    """ViSP's vpAdaptiveGain: λ(x) = (λ0 − λ∞) exp(−λ'0 x / (λ0 − λ∞)) + λ∞,
    with x = ‖e‖. λ0 is the gain at x = 0 (near convergence), λ∞ the gain for
    large errors and λ'0 ≥ 0 the rate at which λ falls at 0 (dλ/dx(0) = −λ'0).
    λ0 = λ∞ gives a constant gain.
    The defaults are ViSP's tutorial values vpAdaptiveGain(4, 0.4, 30).
    """

    gain_at_zero: float = 4.0
    gain_at_infinity: float = 0.4
    slope_at_zero: float = 30.0

    def validate(self, where: str = "adaptive") -> None:
        lam_inf = positive_number(self.gain_at_infinity, f"{where}.gain_at_infinity")
        lam_0 = positive_number(self.gain_at_zero, f"{where}.gain_at_zero")
        if lam_0 < lam_inf:
            raise ConfigError(
                f"{where}.gain_at_zero: expected at least gain_at_infinity "
                f"({lam_inf}), got {lam_0}"
            )
        slope = self.slope_at_zero
        if not isinstance(slope, int | float) or not math.isfinite(slope) or slope < 0:
            raise ConfigError(
                f"{where}.slope_at_zero: expected a non-negative finite number, "
                f"got {slope!r}"
            )

    def __call__(self, x: float) -> float:
        a = self.gain_at_zero - self.gain_at_infinity
        if a == 0.0:
            return self.gain_at_infinity
        return a * math.exp(-self.slope_at_zero * x / a) + self.gain_at_infinity


def se3_exp(V, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """exp(V dt) on SE(3) for a body twist V = [ω; v], as (q, p): the unit
    quaternion (w, x, y, z) and the translation of the displacement.

    With φ = ω dt, ρ = v dt, θ = |φ|:
      q = [cos(θ/2), sin(θ/2) φ/θ]
      p = (I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²) ρ
    (Taylor series below θ = 1e-6). This is the exact motion under a constant
    body twist, ViSP's vpExponentialMap::direct.
    """
    q, p = se3_exp_scalar(V, dt)
    return np.array(q), np.array(p)


def se3_exp_scalar(V, dt: float):
    """se3_exp as two tuples of floats. Scalar arithmetic throughout, since
    np.cross's per-call overhead on 3-vectors outweighs the products; the
    cross products below are np.cross's own formula, so the same bits."""
    wx, wy, wz, rx, ry, rz = (float(c) * dt for c in V[0:6])
    th2 = wx * wx + wy * wy + wz * wz
    th = math.sqrt(th2)
    if th < 1e-6:
        b, c = 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
        s_half = 0.5 - th2 / 48.0  # sin(θ/2)/θ
    else:
        b = (1.0 - math.cos(th)) / th2
        c = (th - math.sin(th)) / (th2 * th)
        s_half = math.sin(0.5 * th) / th
    q = (math.cos(0.5 * th), s_half * wx, s_half * wy, s_half * wz)
    # φ × ρ and φ × (φ × ρ), φ = ω dt, ρ = v dt
    ax, ay, az = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    cx, cy, cz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax
    p = (rx + b * ax + c * cx, ry + b * ay + c * cy, rz + b * az + c * cz)
    return q, p


def quaternion_product(a, b) -> tuple:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def rotation_rows_from_quaternion(q) -> tuple:
    """The rotation matrix of a unit quaternion (w, x, y, z), as three rows
    (tuples of floats)."""
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def rotation_from_quaternion_batch(q) -> np.ndarray:
    """(N, 3, 3) rotations of a stack of unit quaternions (N, 4) in (w, x, y, z)
    order: rotation_rows_from_quaternion on arrays."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return (
        np.array(rotation_rows_from_quaternion(q.T))
        .reshape(3, 3, -1)
        .transpose(2, 0, 1)
    )
