"""The 2½D visual features, their interaction matrix and its inverse.

Feature vector (paper Sec. II, docs/notes.md, section 3):

    s = [p_CdC (3), x_o, y_o, θu_z]

where C is the camera, Cd the desired camera frame (fixed in the world, defined
by the desired tag pose X_CdT), T the tag, X_CdC = X_CdT · X_CT⁻¹,
(x_o, y_o) = (p_CT.x / p_CT.z, p_CT.y / p_CT.z) the normalised image
coordinates of the tag centre and θu the axis-angle vector of R_CdC.

Twist order: this module is the one place in the library that uses the
paper's (and ViSP's) twist order [v; ω]. The camera twist that L_s multiplies
is V_C = [v; ω], the camera's velocity relative to W, expressed in C. Every
other module uses Drake's [ω; v]; convert at the boundary with `paper_twist`.

θu and L_s come in three forms side by side: the numpy one that the servo
loop uses (theta_u, interaction_matrix), a scalar one on Python floats for the
StabilityMonitor (theta_u_from_rows, interaction_matrix_scalar) and a batch
one on stacks of N samples for Π after a run (theta_u_batch,
interaction_matrix_batch). The tests hold each to the numpy form.

The features of the other servo laws follow at the end of the module, in the
same [v; ω] order: IBVS on the tag's four corners (normalised_points,
corner_features, point_interaction_matrix, ibvs_interaction_matrix) and PBVS
on the pose of the camera in the desired camera frame (pbvs_features,
pbvs_interaction_matrix), each with its batch form.
"""

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix


def _as_matrix(R) -> np.ndarray:
    if isinstance(R, RotationMatrix):
        return R.matrix()
    return np.asarray(R, dtype=float).reshape(3, 3)


I3 = np.eye(3)


I3.setflags(write=False)


def _rows(R) -> list:
    """The entries of a 3×3 rotation as nested lists of Python floats."""
    return _as_matrix(R).tolist()


def skew(w) -> np.ndarray:
    """[w]×, the matrix with [w]× a = w × a."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _theta_u_reference(m: np.ndarray) -> np.ndarray:
    """theta_u with numpy operations: the straightforward form of
    `theta_u_from_rows`, for its degenerate inputs and for the tests."""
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


def theta_u_from_rows(rows) -> tuple[float, float, float]:
    """θu of the rotation with entries `rows` (see theta_u), as floats."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = rows
    tr = m00 + m11 + m22
    # np.argmax([tr, m00, m11, m22]): the first of the largest.
    k, top = 0, tr
    if m00 > top:
        k, top = 1, m00
    if m11 > top:
        k, top = 2, m11
    if m22 > top:
        k = 3
    try:
        if k == 0:
            w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
            f = 4.0 * w
            v = [(m21 - m12) / f, (m02 - m20) / f, (m10 - m01) / f]
        else:
            m = rows
            i = k - 1
            j, l = (i + 1) % 3, (i + 2) % 3
            v = [0.0, 0.0, 0.0]
            v[i] = 0.5 * math.sqrt(max(1.0 + m[i][i] - m[j][j] - m[l][l], 0.0))
            f = 4.0 * v[i]
            w = (m[l][j] - m[j][l]) / f
            v[j] = (m[j][i] + m[i][j]) / f
            v[l] = (m[l][i] + m[i][l]) / f
    except ZeroDivisionError:  # not a rotation: numpy's infs and NaNs
        with np.errstate(divide="ignore", invalid="ignore"):
            return tuple(_theta_u_reference(np.array(rows)).tolist())
    vx, vy, vz = v
    if w < 0.0:
        w, vx, vy, vz = -w, -vx, -vy, -vz
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    if n < 1e-12:
        g = max(w, 1e-300)
        return 2.0 * vx / g, 2.0 * vy / g, 2.0 * vz / g  # θ ≈ 2 n / w, small θ
    g = 2.0 * math.atan2(n, w)
    return g * vx / n, g * vy / n, g * vz / n


def theta_u(R) -> np.ndarray:
    """The axis-angle vector θu of a rotation (θ ∈ [0, π]).

    Goes through a unit quaternion (Shepperd's method, which picks the largest
    diagonal term and so stays accurate near θ = 0 and θ = π), then
    θu = 2 atan2(|q_v|, q_w) q_v / |q_v| with q_w ≥ 0.
    """
    return np.array(theta_u_from_rows(_rows(R)))


def theta_u_batch(R) -> np.ndarray:
    """(N, 3) θu of a stack of rotations (N, 3, 3): theta_u_from_rows's
    Shepperd method, θ ∈ [0, π], on arrays. Where a matrix is not a rotation
    the division gives NaN or inf (no error)."""
    m = np.asarray(R, dtype=float)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # np.argmax's first of the largest, as theta_u_from_rows.
    k = np.argmax(np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]]), axis=0)
    w = np.empty(len(m))
    v = np.empty((len(m), 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        w0 = 0.5 * np.sqrt(np.maximum(1.0 + tr, 0.0))
        f = 4.0 * w0
        v0 = (
            np.stack(
                [
                    m[:, 2, 1] - m[:, 1, 2],
                    m[:, 0, 2] - m[:, 2, 0],
                    m[:, 1, 0] - m[:, 0, 1],
                ],
                axis=1,
            )
            / f[:, None]
        )
        sel = k == 0
        w[sel], v[sel] = w0[sel], v0[sel]
        for i in range(3):
            j, l = (i + 1) % 3, (i + 2) % 3
            sel = k == i + 1
            mi = m[sel]
            vi = 0.5 * np.sqrt(
                np.maximum(1.0 + mi[:, i, i] - mi[:, j, j] - mi[:, l, l], 0.0)
            )
            f = 4.0 * vi
            w[sel] = (mi[:, l, j] - mi[:, j, l]) / f
            v[sel, i] = vi
            v[sel, j] = (mi[:, j, i] + mi[:, i, j]) / f
            v[sel, l] = (mi[:, l, i] + mi[:, i, l]) / f
        flip = w < 0.0
        w[flip], v[flip] = -w[flip], -v[flip]
        n = np.sqrt((v * v).sum(axis=1))
        g = np.where(n < 1e-12, 2.0 / np.maximum(w, 1e-300), 2.0 * np.arctan2(n, w) / n)
    return g[:, None] * v


def _L_omega_coefficient(x: float, y: float, z: float) -> float:
    """c = (1 − (θ/2) cot(θ/2)) / θ² of L_ω = I + ½[θu]× + c [θu]×² for
    θu = (x, y, z) (see L_omega); 1/12 + θ²/720 below θ = 1e-4."""
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-4:
        return 1.0 / 12.0 + th**2 / 720.0
    return (1.0 - 0.5 * th / math.tan(0.5 * th)) / th**2


def _L_omega(tu) -> np.ndarray:
    """L_ω from θu (three floats), see L_omega."""
    x, y, z = tu
    c = _L_omega_coefficient(x, y, z)
    S = skew(tu)
    return I3 + 0.5 * S + c * (S @ S)


def _L_omega_row3(tu) -> tuple[float, float, float]:
    """_L_omega(tu)[2], bit for bit: [θu]×² by numpy's 3×3 product, the
    element-wise (I + ½[θu]×) + c [θu]×² of its third row in scalars."""
    x, y, z = tu
    c = _L_omega_coefficient(x, y, z)
    S = skew(tu)
    q0, q1, q2 = (S @ S)[2].tolist()
    return (0.0 + 0.5 * -y) + c * q0, (0.0 + 0.5 * x) + c * q1, 1.0 + c * q2


def L_omega(R) -> np.ndarray:
    """L_ω with d(θu)/dt = L_ω ω for θu of R_CdC and ω the camera's angular
    velocity in C:

        L_ω = I + (θ/2)[u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²

    Written with [θu]× so that it stays smooth at θ = 0: the last coefficient
    is 1 − (θ/2) cot(θ/2) = θ²/12 + θ⁴/720 + … .
    """
    return _L_omega(theta_u_from_rows(_rows(R)))


def features_with_rotation(X_CT: RigidTransform, X_CdT: RigidTransform):
    """features_from_pose, plus R_CdC's entries (`_rows`) and θu as floats:
    (s, Z, tu, rows, tu_floats)."""
    X_CdC = X_CdT @ X_CT.inverse()
    (r00, r01, r02, t0), (r10, r11, r12, t1), (r20, r21, r22, t2) = (
        X_CdC.GetAsMatrix34().tolist()
    )
    rows = [[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]]
    px, py, Z = X_CT.translation().tolist()
    tu = theta_u_from_rows(rows)
    if Z == 0.0:  # numpy's ±inf (with its warning), not ZeroDivisionError
        px, py = np.float64(px), np.float64(py)
    s = np.array([t0, t1, t2, px / Z, py / Z, tu[2]])
    return s, Z, np.array(tu), rows, tu


def features_from_pose(X_CT: RigidTransform, X_CdT: RigidTransform):
    """Returns (s, Z, tu): s (6,) = [p_CdC, x_o, y_o, θu_z], Z = p_CT.z the
    depth of the tag centre, tu = θu(R_CdC) (3,)."""
    s, Z, tu, _, _ = features_with_rotation(X_CT, X_CdT)
    return s, Z, tu


def _interaction_matrix(R_CdC, tu, x: float, y: float, Z: float) -> np.ndarray:
    """interaction_matrix with θu(R_CdC) given (three floats)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_CdC
    l0, l1, l2 = _L_omega_row3(tu)
    return np.array(
        [
            [r00, r01, r02, 0.0, 0.0, 0.0],
            [r10, r11, r12, 0.0, 0.0, 0.0],
            [r20, r21, r22, 0.0, 0.0, 0.0],
            [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
            [0.0, 0.0, 0.0, l0, l1, l2],
        ],
        dtype=float,
    )


def interaction_matrix(R_CdC, x: float, y: float, Z: float) -> np.ndarray:
    """L_s (6×6) with ṡ = L_s [v; ω] (paper order, twist in C; the L_s of
    eq. 2, 7 and 10):

    rows 1-3: [ R_CdC , 0 ]
    row 4:    [ -1/Z, 0, x/Z,  x*y, -(1+x²),  y ]
    row 5:    [ 0, -1/Z, y/Z, 1+y²,   -x*y,  -x ]
    row 6:    [ 0, 0, 0, third row of L_ω ]
    """
    rows = _rows(R_CdC)
    return _interaction_matrix(rows, theta_u_from_rows(rows), x, y, Z)


def _interaction_matrix_inverse(R_CdC, tu, x: float, y: float, Z: float):
    """interaction_matrix_inverse with θu(R_CdC) given (three floats)."""
    L = _interaction_matrix(R_CdC, tu, x, y, Z)
    Rt = L[0:3, 0:3].T
    B = L[3:6, 0:3]
    C_inv = np.linalg.inv(L[3:6, 3:6])
    L_inv = np.zeros((6, 6))
    L_inv[0:3, 0:3] = Rt
    L_inv[3:6, 0:3] = -C_inv @ B @ Rt
    L_inv[3:6, 3:6] = C_inv
    return L_inv


def interaction_matrix_inverse(R_CdC, x: float, y: float, Z: float) -> np.ndarray:
    """L_s⁻¹ in closed form. With L_s = [[R, 0], [B, C]] (B: rows 4-6 of the
    v columns, C: rows 4-6 of the ω columns), v = Rᵀ ṡ₁₋₃ and then
    ω = C⁻¹ (ṡ₄₋₆ − B v), so L_s⁻¹ = [[Rᵀ, 0], [−C⁻¹ B Rᵀ, C⁻¹]]."""
    rows = _rows(R_CdC)
    return _interaction_matrix_inverse(rows, theta_u_from_rows(rows), x, y, Z)


def _L_omega_row3_scalar(x: float, y: float, z: float) -> tuple[float, float, float]:
    """The third row of L_ω for θu = (x, y, z), by scalar arithmetic:
    I + ½[θu]× + c [θu]×² with [θu]×² = θu θuᵀ − θ² I written out."""
    c = _L_omega_coefficient(x, y, z)
    return -0.5 * y + c * (x * z), 0.5 * x + c * (y * z), 1.0 + c * (-y * y - x * x)


def interaction_matrix_scalar(rows, tu, x: float, y: float, Z: float):
    """interaction_matrix from R_CdC's entries and its θu, as one array."""
    if not Z:  # numpy's ±inf (with its warning), not ZeroDivisionError
        Z = np.float64(Z)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    l0, l1, l2 = _L_omega_row3_scalar(*tu)
    return np.array(
        [
            [r00, r01, r02, 0.0, 0.0, 0.0],
            [r10, r11, r12, 0.0, 0.0, 0.0],
            [r20, r21, r22, 0.0, 0.0, 0.0],
            [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
            [0.0, 0.0, 0.0, l0, l1, l2],
        ]
    )


def interaction_matrix_inverse_scalar(rows, tu, x: float, y: float, Z: float):
    """interaction_matrix_inverse from R_CdC's entries and its θu, with C⁻¹
    by cofactors and −C⁻¹ B Rᵀ written out."""
    if not Z:  # numpy's ±inf (with its warning), not ZeroDivisionError
        Z = np.float64(Z)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    # C: rows 4-6 of the ω columns.
    c00, c01, c02 = x * y, -(1.0 + x * x), y
    c10, c11, c12 = 1.0 + y * y, -x * y, -x
    c20, c21, c22 = _L_omega_row3_scalar(*tu)
    a00 = c11 * c22 - c12 * c21
    a10 = c12 * c20 - c10 * c22
    a20 = c10 * c21 - c11 * c20
    det = c00 * a00 + c01 * a10 + c02 * a20
    if det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    # K = C⁻¹ = adj(C) / det
    k00, k01, k02 = (
        a00 / det,
        (c02 * c21 - c01 * c22) / det,
        (c01 * c12 - c02 * c11) / det,
    )
    k10, k11, k12 = (
        a10 / det,
        (c00 * c22 - c02 * c20) / det,
        (c02 * c10 - c00 * c12) / det,
    )
    k20, k21, k22 = (
        a20 / det,
        (c01 * c20 - c00 * c21) / det,
        (c00 * c11 - c01 * c10) / det,
    )
    # D = −C⁻¹ B, B = [[−1/Z, 0, x/Z], [0, −1/Z, y/Z], [0, 0, 0]]
    xz, yz = x / Z, y / Z
    d00, d01, d02 = k00 / Z, k01 / Z, -(k00 * xz + k01 * yz)
    d10, d11, d12 = k10 / Z, k11 / Z, -(k10 * xz + k11 * yz)
    d20, d21, d22 = k20 / Z, k21 / Z, -(k20 * xz + k21 * yz)
    # D Rᵀ: entry (i, j) is D's row i · R's row j.
    return np.array(
        [
            [r00, r10, r20, 0.0, 0.0, 0.0],
            [r01, r11, r21, 0.0, 0.0, 0.0],
            [r02, r12, r22, 0.0, 0.0, 0.0],
            [
                d00 * r00 + d01 * r01 + d02 * r02,
                d00 * r10 + d01 * r11 + d02 * r12,
                d00 * r20 + d01 * r21 + d02 * r22,
                k00,
                k01,
                k02,
            ],
            [
                d10 * r00 + d11 * r01 + d12 * r02,
                d10 * r10 + d11 * r11 + d12 * r12,
                d10 * r20 + d11 * r21 + d12 * r22,
                k10,
                k11,
                k12,
            ],
            [
                d20 * r00 + d21 * r01 + d22 * r02,
                d20 * r10 + d21 * r11 + d22 * r12,
                d20 * r20 + d21 * r21 + d22 * r22,
                k20,
                k21,
                k22,
            ],
        ]
    )


def interaction_matrix_batch(R_CdC, tu, x, y, Z) -> np.ndarray:
    """(N, 6, 6) L_s (interaction_matrix) from a stack of R_CdC (N, 3, 3),
    their θu (N, 3) and x, y, Z (N,), with interaction_matrix_scalar's
    arithmetic for L_ω's third row. Z = 0 gives inf or NaN (no error)."""
    tx, ty, tz = np.asarray(tu, dtype=float).T
    th = np.sqrt(tx * tx + ty * ty + tz * tz)
    with np.errstate(divide="ignore", invalid="ignore"):
        # _L_omega_coefficient: a series below θ = 1e-4.
        c = np.where(
            th < 1e-4,
            1.0 / 12.0 + th**2 / 720.0,
            (1.0 - 0.5 * th / np.tan(0.5 * th)) / th**2,
        )
        L = np.zeros((len(x), 6, 6))
        L[:, 0:3, 0:3] = R_CdC
        L[:, 3, 0] = -1.0 / Z
        L[:, 3, 2] = x / Z
        L[:, 4, 1] = -1.0 / Z
        L[:, 4, 2] = y / Z
    L[:, 3, 3], L[:, 3, 4], L[:, 3, 5] = x * y, -(1.0 + x * x), y
    L[:, 4, 3], L[:, 4, 4], L[:, 4, 5] = 1.0 + y * y, -x * y, -x
    # The third row of L_ω, as _L_omega_row3_scalar.
    L[:, 5, 3] = -0.5 * ty + c * (tx * tz)
    L[:, 5, 4] = 0.5 * tx + c * (ty * tz)
    L[:, 5, 5] = 1.0 + c * (-ty * ty - tx * tx)
    return L


def paper_twist(V_drake) -> np.ndarray:
    """[ω; v] (Drake) → [v; ω] (paper). The map is its own inverse."""
    V = np.asarray(V_drake, dtype=float)
    return np.concatenate([V[3:6], V[0:3]])


drake_twist = paper_twist  # [v; ω] (paper) → [ω; v] (Drake)


# --- the features of the other servo laws ----------------------------------------

# The servo laws with features here: the paper's 2½D law (eq. 2), IBVS, PBVS.
SERVO_LAWS = ("2.5d", "ibvs", "pbvs")
# Where IBVS takes its L̂: at the current features, at the goal, or their
# mean (Chaumette & Hutchinson 2006, Part I, "IBVS").
IBVS_INTERACTIONS = ("current", "desired", "mean")
#
# IBVS and PBVS as Chaumette & Hutchinson write them ("Visual servo control,
# Part I", IEEE Robotics & Automation Magazine, 2006), in the same [v; ω]
# order as L_s above:
#
#   IBVS: s = [x_1, y_1, …, x_4, y_4], the normalised image coordinates of the
#         tag's four corners, L_x (2×6 per point) at the current x, y and the
#         corner's depth Z.
#   PBVS: s = [p_CdC; θu(R_CdC)], the camera's pose in the desired camera
#         frame, s* = 0, L = [[R_CdC, 0], [0, L_ω]]; its v = −λ R_CdCᵀ p_CdC
#         moves the camera's origin on a straight line in Cd.


def normalised_points(corners_px, K) -> np.ndarray:
    """(2n,) [x_1, y_1, …] of pixel points (n×2) by K⁻¹: y = (v − c_y) / f_y,
    x = (u − c_x − K₀₁ y) / f_x (K₀₁ the skew, zero for a pinhole)."""
    uv = np.asarray(corners_px, dtype=float).reshape(-1, 2)
    K = np.asarray(K, dtype=float)
    y = (uv[:, 1] - K[1, 2]) / K[1, 1]
    x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    return np.stack([x, y], axis=1).reshape(-1)


def corner_features(X_CT: RigidTransform, p_TQ) -> tuple[np.ndarray, np.ndarray]:
    """(s (2n,), Z (n,)): the normalised image coordinates [x_1, y_1, …] of the
    points p_TQ (n×3, in T; the tag's corners for IBVS) seen from C at X_CT,
    and their depths Z_i = p_CQi.z."""
    p_CQ = X_CT.rotation().matrix() @ np.asarray(p_TQ, dtype=float).T
    p_CQ = p_CQ.T + X_CT.translation()
    Z = p_CQ[:, 2]
    return (p_CQ[:, 0:2] / Z[:, None]).reshape(-1), Z


def point_interaction_matrix(x: float, y: float, Z: float) -> np.ndarray:
    """L_x (2×6) of one image point, d(x, y)/dt = L_x [v; ω] (Chaumette &
    Hutchinson 2006, eq. 11; rows 4-5 of the 2½D L_s):

        [ -1/Z   0    x/Z    x·y    -(1 + x²)   y ]
        [  0   -1/Z   y/Z   1 + y²    -x·y     -x ]
    """
    return np.array(
        [
            [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
        ]
    )


def ibvs_interaction_matrix(s, Z) -> np.ndarray:
    """L (2n×6): the point_interaction_matrix of each point of s = [x_1, y_1,
    …] at its depth Z_i, stacked."""
    xy = np.asarray(s, dtype=float).reshape(-1, 2)
    Z = np.asarray(Z, dtype=float).reshape(-1)
    return np.vstack(
        [point_interaction_matrix(x, y, z) for (x, y), z in zip(xy, Z, strict=True)]
    )


def ibvs_interaction_matrix_batch(s, Z) -> np.ndarray:
    """(N, 2n, 6) ibvs_interaction_matrix of a stack of s (N, 2n) and Z
    (N, n). Z = 0 gives inf or NaN (no error)."""
    s = np.asarray(s, dtype=float)
    N = len(s)
    x, y = s.reshape(N, -1, 2)[:, :, 0], s.reshape(N, -1, 2)[:, :, 1]
    Z = np.asarray(Z, dtype=float).reshape(x.shape)
    L = np.zeros((N, x.shape[1], 2, 6))
    with np.errstate(divide="ignore", invalid="ignore"):
        L[:, :, 0, 0] = -1.0 / Z
        L[:, :, 0, 2] = x / Z
        L[:, :, 1, 1] = -1.0 / Z
        L[:, :, 1, 2] = y / Z
    L[:, :, 0, 3], L[:, :, 0, 4], L[:, :, 0, 5] = x * y, -(1.0 + x * x), y
    L[:, :, 1, 3], L[:, :, 1, 4], L[:, :, 1, 5] = 1.0 + y * y, -x * y, -x
    return L.reshape(N, -1, 6)


def pbvs_features(X_CT: RigidTransform, X_CdT: RigidTransform) -> np.ndarray:
    """s (6,) = [p_CdC; θu(R_CdC)] with X_CdC = X_CdT · X_CT⁻¹ (s* = 0)."""
    X_CdC = X_CdT @ X_CT.inverse()
    return np.concatenate([X_CdC.translation(), theta_u(X_CdC.rotation())])


def pbvs_interaction_matrix(R_CdC) -> np.ndarray:
    """L (6×6) with d[p_CdC; θu]/dt = L [v; ω]: [[R_CdC, 0], [0, L_ω]]."""
    L = np.zeros((6, 6))
    L[0:3, 0:3] = _as_matrix(R_CdC)
    L[3:6, 3:6] = L_omega(R_CdC)
    return L


def pbvs_interaction_matrix_batch(R_CdC, tu) -> np.ndarray:
    """(N, 6, 6) pbvs_interaction_matrix from a stack of R_CdC (N, 3, 3) and
    their θu (N, 3), L_ω = I + ½[θu]× + c [θu]×² on arrays."""
    tu = np.asarray(tu, dtype=float).reshape(-1, 3)
    tx, ty, tz = tu.T
    th = np.sqrt(tx * tx + ty * ty + tz * tz)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(
            th < 1e-4,
            1.0 / 12.0 + th**2 / 720.0,
            (1.0 - 0.5 * th / np.tan(0.5 * th)) / th**2,
        )
    S = np.zeros((len(tu), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -tz, ty, -tx
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = tz, -ty, tx
    L = np.zeros((len(tu), 6, 6))
    L[:, 0:3, 0:3] = R_CdC
    L[:, 3:6, 3:6] = I3 + 0.5 * S + c[:, None, None] * (S @ S)
    return L
