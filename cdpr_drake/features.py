"""The 2½D visual features, their interaction matrix and its inverse.

Feature vector (paper Sec. II, DESIGN.md section 3):

    s = [p_CdC (3), x_o, y_o, θu_z]

where C is the camera, Cd the desired camera frame (fixed in the world, defined
by the desired tag pose X_CdT), T the tag, X_CdC = X_CdT · X_CT⁻¹,
(x_o, y_o) = (p_CT.x / p_CT.z, p_CT.y / p_CT.z) the normalised image
coordinates of the tag centre and θu the axis-angle vector of R_CdC.

Twist order: this module is the one place in the library that uses the
paper's (and ViSP's) twist order [v; ω]. The camera twist that L_s multiplies
is V_C = [v; ω], the camera's velocity relative to W, expressed in C. Every
other module uses Drake's [ω; v]; convert at the boundary with `paper_twist`.
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix


def _as_matrix(R) -> np.ndarray:
    if isinstance(R, RotationMatrix):
        return R.matrix()
    return np.asarray(R, dtype=float).reshape(3, 3)


def skew(w) -> np.ndarray:
    """[w]×, the matrix with [w]× a = w × a."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def theta_u(R) -> np.ndarray:
    """The axis-angle vector θu of a rotation (θ ∈ [0, π]).

    Goes through a unit quaternion (Shepperd's method, which picks the largest
    diagonal term and so stays accurate near θ = 0 and θ = π), then
    θu = 2 atan2(|q_v|, q_w) q_v / |q_v| with q_w ≥ 0.
    """
    m = _as_matrix(R)
    tr = np.trace(m)
    diag = np.diag(m)
    k = int(np.argmax([tr, *diag]))
    if k == 0:
        w = 0.5 * np.sqrt(max(1.0 + tr, 0.0))
        v = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
        v = v / (4.0 * w)
    else:
        i = k - 1
        j, l = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = 0.5 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[l, l], 0.0))
        w = (m[l, j] - m[j, l]) / (4.0 * v[i])
        v[j] = (m[j, i] + m[i, j]) / (4.0 * v[i])
        v[l] = (m[l, i] + m[i, l]) / (4.0 * v[i])
    if w < 0.0:
        w, v = -w, -v
    n = np.linalg.norm(v)
    if n < 1e-12:
        return 2.0 * v / max(w, 1e-300)  # θ ≈ 2 n / w for small θ
    return 2.0 * np.arctan2(n, w) * v / n


def L_omega(R) -> np.ndarray:
    """L_ω with d(θu)/dt = L_ω ω for θu of R_CdC and ω the camera's angular
    velocity in C:

        L_ω = I + (θ/2)[u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²

    Written with [θu]× so that it stays smooth at θ = 0: the last coefficient
    is 1 − (θ/2) cot(θ/2) = θ²/12 + θ⁴/720 + … .
    """
    tu = theta_u(R)
    th = np.linalg.norm(tu)
    if th < 1e-4:
        c = 1.0 / 12.0 + th**2 / 720.0
    else:
        c = (1.0 - 0.5 * th / np.tan(0.5 * th)) / th**2
    S = skew(tu)
    return np.eye(3) + 0.5 * S + c * (S @ S)


def features_from_pose(X_CT: RigidTransform, X_CdT: RigidTransform):
    """Returns (s, Z, tu): s (6,) = [p_CdC, x_o, y_o, θu_z], Z = p_CT.z the
    depth of the tag centre, tu = θu(R_CdC) (3,)."""
    X_CdC = X_CdT @ X_CT.inverse()
    p_CT = X_CT.translation()
    Z = float(p_CT[2])
    tu = theta_u(X_CdC.rotation())
    s = np.concatenate([X_CdC.translation(), [p_CT[0] / Z, p_CT[1] / Z, tu[2]]])
    return s, Z, tu


def interaction_matrix(R_CdC, x: float, y: float, Z: float) -> np.ndarray:
    """L_s (6×6) with ṡ = L_s [v; ω] (paper order, twist in C):

    rows 1-3: [ R_CdC , 0 ]
    row 4:    [ -1/Z, 0, x/Z,  x*y, -(1+x²),  y ]
    row 5:    [ 0, -1/Z, y/Z, 1+y²,   -x*y,  -x ]
    row 6:    [ 0, 0, 0, third row of L_ω ]
    """
    L = np.zeros((6, 6))
    L[0:3, 0:3] = _as_matrix(R_CdC)
    L[3] = [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y]
    L[4] = [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x]
    L[5, 3:6] = L_omega(R_CdC)[2]
    return L


def interaction_matrix_inverse(R_CdC, x: float, y: float, Z: float) -> np.ndarray:
    """L_s⁻¹ in closed form. With L_s = [[R, 0], [B, C]] (B: rows 4-6 of the
    v columns, C: rows 4-6 of the ω columns), v = Rᵀ ṡ₁₋₃ and then
    ω = C⁻¹ (ṡ₄₋₆ − B v), so L_s⁻¹ = [[Rᵀ, 0], [−C⁻¹ B Rᵀ, C⁻¹]]."""
    L = interaction_matrix(R_CdC, x, y, Z)
    Rt = L[0:3, 0:3].T
    B = L[3:6, 0:3]
    C_inv = np.linalg.inv(L[3:6, 3:6])
    L_inv = np.zeros((6, 6))
    L_inv[0:3, 0:3] = Rt
    L_inv[3:6, 0:3] = -C_inv @ B @ Rt
    L_inv[3:6, 3:6] = C_inv
    return L_inv


def paper_twist(V_drake) -> np.ndarray:
    """[ω; v] (Drake) → [v; ω] (paper). The map is its own inverse."""
    V = np.asarray(V_drake, dtype=float)
    return np.concatenate([V[3:6], V[0:3]])


drake_twist = paper_twist  # [v; ω] (paper) → [ω; v] (Drake)
