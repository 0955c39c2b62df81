"""Cable kinematics and statics of a CDPR, as plain functions.

Conventions (docs/notes.md, section 2):
- Cable i runs from the exit point A_i (fixed in W) to the anchor B_i (fixed in
  P). u_i is the unit vector from A_i to B_i; positive l̇ lengthens a cable.
- Twists are Drake spatial velocities [ω; v]. The paper's eq. 6 writes the
  Jacobian for [v; ω]; here its two column blocks are swapped to match.

The Jacobian comes in three forms side by side: jacobian (numpy, the control
path), jacobian_scalar (Python floats, the StabilityMonitor) and
jacobian_batch (N poses at once, Π after a run).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from scipy.optimize import linprog

# Defined in cdpr_drake.model.pose; many modules import them from here.
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg as pose_from_xyz_rxyz_deg
from cdpr_drake.model.pose import xyz_rxyz_deg_from_pose as xyz_rxyz_deg_from_pose
from cdpr_drake.model.robot import Robot

GRAVITY_W = np.array([0.0, 0.0, -9.81])


def cross_rows(a, b, out=None) -> np.ndarray:
    """a_i × b_i for every row of two (m×3) arrays, as an (m×3) array (into
    `out` if given).

    np.cross's own products and differences, so the same bits, as nine
    ufunc calls on column views: for m ≈ 8 np.cross's generic axis handling
    costs more than the products themselves."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(ay * bz, az * by, out=out[:, 0])
    np.subtract(az * bx, ax * bz, out=out[:, 1])
    np.subtract(ax * by, ay * bx, out=out[:, 2])
    return out


def cross3(a, b) -> np.ndarray:
    """a × b for two 3-vectors by scalar arithmetic: np.cross's formula, so
    the same bits, without its per-call overhead."""
    ax, ay, az = (float(c) for c in a)
    bx, by, bz = (float(c) for c in b)
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def _cable_vectors(robot: Robot, R_WP: np.ndarray, p_WP: np.ndarray):
    p_PB_W = robot.p_PB @ R_WP.T
    p_AB_W = p_WP + p_PB_W - robot.p_WA
    # np.linalg.norm(p_AB_W, axis=1), the same sum, without its dispatch.
    d = np.sqrt((p_AB_W * p_AB_W).sum(axis=1))
    return p_AB_W, d, p_AB_W / d[:, None], p_PB_W


def cable_vectors(robot: Robot, X_WP: RigidTransform):
    """Returns (p_AB_W, d, u_W, p_PB_W) for every cable at pose X_WP.

    p_AB_W (m×3): from A_i to B_i in W. d (m): the distances |A_i B_i|.
    u_W (m×3): unit vectors A_i → B_i in W. p_PB_W (m×3): from P's origin to
    B_i, expressed in W.
    """
    return _cable_vectors(robot, X_WP.rotation().matrix(), X_WP.translation())


def cable_lengths(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """Inverse geometric model: the distances |A_i B_i| at pose X_WP."""
    return cable_vectors(robot, X_WP)[1]


def jacobian(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """The forward Jacobian A of eq. 5-6, expressed in P: l̇ = A V_WP_P with the
    platform twist V_WP_P = [ω; v] in P. Row i is [(b_i × u_i)ᵀ, u_iᵀ]."""
    R_WP = X_WP.rotation().matrix()
    _, _, u_W, _ = _cable_vectors(robot, R_WP, X_WP.translation())
    A = np.empty((u_W.shape[0], 6))
    A[:, 3:6] = u_W @ R_WP  # rows: u_P = R_PW u_i
    cross_rows(robot.p_PB, A[:, 3:6], out=A[:, 0:3])  # eq. 6, [ω; v] order
    return A


def jacobian_scalar(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """jacobian (eq. 6) by scalar arithmetic on Python floats, for the
    StabilityMonitor: faster than numpy's small-array calls for m ≈ 8,
    equal to jacobian to a few ulps but not bit for bit (BLAS rounds
    jacobian's 3×3 products its own way), so the control path keeps
    jacobian. The cable vectors are taken straight in P:
    p_AB_P = R_WPᵀ (p_WP − p_WA) + p_PB, u = p_AB_P / d."""
    (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz) = (
        X_WP.GetAsMatrix34().tolist()
    )
    rows = []
    for (ax, ay, az), (bx, by, bz) in zip(
        robot.p_WA.tolist(), robot.p_PB.tolist(), strict=True
    ):
        qx, qy, qz = tx - ax, ty - ay, tz - az
        px = qx * r00 + qy * r10 + qz * r20 + bx
        py = qx * r01 + qy * r11 + qz * r21 + by
        pz = qx * r02 + qy * r12 + qz * r22 + bz
        d = math.sqrt(px * px + py * py + pz * pz) or math.nan  # 0/0 as numpy
        ux, uy, uz = px / d, py / d, pz / d
        rows.append(
            (by * uz - bz * uy, bz * ux - bx * uz, bx * uy - by * ux, ux, uy, uz)
        )
    return np.array(rows).reshape(-1, 6)


def jacobian_batch(robot: Robot, R_WP, p_WP) -> np.ndarray:
    """(N, m, 6) A of eq. 6 at N poses (R_WP (N, 3, 3), p_WP (N, 3)), in
    jacobian's [ω; v] column order, with the cable vectors straight in P as
    jacobian_scalar. A cable whose exit and anchor points coincide gives a
    row of NaN (0/0, as jacobian_scalar)."""
    q = p_WP[:, None, :] - robot.p_WA[None, :, :]  # (N, m, 3)
    p = q @ R_WP + robot.p_PB  # rows: R_WPᵀ q_i + p_PB_i
    d = np.sqrt((p * p).sum(axis=2, keepdims=True))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = p / np.where(d == 0.0, np.nan, d)
    A = np.empty(p.shape[:2] + (6,))
    A[..., 0:3] = np.cross(robot.p_PB, u)  # eq. 6, [ω; v] order
    A[..., 3:6] = u
    return A


def wrench_matrix(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """W (6×m): the wrench [torque; force] about P's origin, in W, that unit
    tensions apply to the platform. A cable pulls B_i towards A_i, so column i
    is [p_PBi × (−u_i); −u_i]; it equals −Aᵀ re-expressed in W."""
    _, _, u_W, p_PB_W = cable_vectors(robot, X_WP)
    f = -u_W
    return np.vstack([cross_rows(p_PB_W, f).T, f.T])


def gravity_wrench(
    robot: Robot, X_WP: RigidTransform, gravity_W=GRAVITY_W
) -> np.ndarray:
    """Gravity's wrench [torque; force] about P's origin, in W."""
    f = robot.mass * np.asarray(gravity_W)
    p_PScm_W = X_WP.rotation().matrix() @ robot.p_PScm
    return np.concatenate([cross3(p_PScm_W, f), f])


def static_tensions(
    robot: Robot,
    X_WP: RigidTransform,
    tau_min: float = 0.0,
    tau_max: float | None = None,
    cables=None,
    gravity_W=GRAVITY_W,
):
    """Tensions τ ∈ [tau_min, tau_max] that hold the platform still at X_WP,
    W τ = −w_g, by linear programming (HiGHS). `cables` restricts which cables
    may pull (the others are held at 0). Among the feasible sets it returns the
    one with the largest smallest tension, which keeps every cable well away
    from slack. Returns None if no such tensions exist.
    """
    m = robot.num_cables
    active = np.ones(m, bool) if cables is None else np.isin(np.arange(m), cables)
    tau_max = robot.max_tension if tau_max is None else tau_max
    W = wrench_matrix(robot, X_WP)[:, active]
    w_g = gravity_wrench(robot, X_WP, gravity_W)
    k = int(active.sum())
    # Variables [τ_active; t]: maximise t subject to τ_i ≥ t ≥ tau_min.
    c = np.zeros(k + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-np.eye(k), np.ones((k, 1))])
    A_eq = np.hstack([W, np.zeros((6, 1))])
    bounds = [(tau_min, tau_max)] * k + [(tau_min, tau_max)]
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(k),
        A_eq=A_eq,
        b_eq=-w_g,
        bounds=bounds,
        method="highs",
    )
    if res.status != 0:
        return None
    tau = np.zeros(m)
    tau[active] = res.x[:k]
    return tau


def unstretched_lengths(robot: Robot, X_WP: RigidTransform, tensions) -> np.ndarray:
    """Unstretched lengths l that give `tensions` at rest at X_WP, from the
    cable law τ = (EA / l)(d − l): l = EA d / (EA + τ)."""
    d = cable_lengths(robot, X_WP)
    return robot.EA * d / (robot.EA + np.asarray(tensions, dtype=float))


def pretensioned_lengths(
    robot: Robot, X_WP: RigidTransform, tau_min: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Unstretched lengths with every cable taut (τ ≥ tau_min) at X_WP.

    The tensions are the static solution of `static_tensions`, so the platform
    starts at rest in equilibrium. Returns (lengths, tensions).
    """
    tau = static_tensions(robot, X_WP, tau_min=tau_min)
    if tau is None:
        raise ValueError(
            f"initial pose: the cables cannot hold the platform with every "
            f"tension ≥ {tau_min} N"
        )
    return unstretched_lengths(robot, X_WP, tau), tau


def rpy_deg(X: RigidTransform) -> np.ndarray:
    """Drake roll-pitch-yaw of a pose, in degrees (for reports)."""
    return np.degrees(RollPitchYaw(X.rotation()).vector())
