"""Cable kinematics and statics of a CDPR, as plain functions.

Conventions (../shared/DESIGN.md section 2):
- Cable i runs from the exit point A_i (fixed in W) to the anchor B_i (fixed in
  P). u_i is the unit vector from A_i to B_i; positive l̇ lengthens a cable.
- Twists are Drake spatial velocities [ω; v]. The paper's eq. 6 writes the
  Jacobian for [v; ω]; here its two column blocks are swapped to match.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from scipy.optimize import linprog

from cdpr_drake.robot import Robot

GRAVITY_W = np.array([0.0, 0.0, -9.81])


def pose_from_xyz_rxyz_deg(xyz, rxyz_deg) -> RigidTransform:
    """A pose from the paper's [x, y, z; a, b, c] with ViSP's Rxyz Euler
    angles in degrees: R = Rx(a) Ry(b) Rz(c) (intrinsic X-Y-Z). That is not
    Drake's RollPitchYaw, which is R = Rz(y) Ry(p) Rx(r)."""
    a, b, c = np.radians(rxyz_deg)
    R = (
        RotationMatrix.MakeXRotation(a)
        @ RotationMatrix.MakeYRotation(b)
        @ RotationMatrix.MakeZRotation(c)
    )
    return RigidTransform(R, np.asarray(xyz, dtype=float))


def xyz_rxyz_deg_from_pose(X: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of pose_from_xyz_rxyz_deg."""
    R = X.rotation().matrix()
    # R = Rx(a) Ry(b) Rz(c): R[0,2] = sin b, R[1,2] = -sin a cos b, ...
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    a = np.arctan2(-R[1, 2], R[2, 2])
    c = np.arctan2(-R[0, 1], R[0, 0])
    return X.translation().copy(), np.degrees([a, b, c])


def cable_vectors(robot: Robot, X_WP: RigidTransform):
    """Returns (p_AB_W, d, u_W, p_PB_W) for every cable at pose X_WP.

    p_AB_W (m×3): from A_i to B_i in W. d (m): the distances |A_i B_i|.
    u_W (m×3): unit vectors A_i → B_i in W. p_PB_W (m×3): from P's origin to
    B_i, expressed in W.
    """
    R_WP = X_WP.rotation().matrix()
    p_PB_W = robot.p_PB @ R_WP.T
    p_AB_W = X_WP.translation() + p_PB_W - robot.p_WA
    d = np.linalg.norm(p_AB_W, axis=1)
    return p_AB_W, d, p_AB_W / d[:, None], p_PB_W


def cable_lengths(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """Inverse geometric model: the distances |A_i B_i| at pose X_WP."""
    return cable_vectors(robot, X_WP)[1]


def jacobian(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """The forward Jacobian A of eq. 5-6, expressed in P: l̇ = A V_WP_P with the
    platform twist V_WP_P = [ω; v] in P. Row i is [(b_i × u_i)ᵀ, u_iᵀ]."""
    _, _, u_W, _ = cable_vectors(robot, X_WP)
    u_P = u_W @ X_WP.rotation().matrix()  # Rows: R_PW u_i.
    b_P = robot.p_PB
    return np.hstack([np.cross(b_P, u_P), u_P])  # eq. 6, [ω; v] order


def wrench_matrix(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """W (6×m): the wrench [torque; force] about P's origin, in W, that unit
    tensions apply to the platform. A cable pulls B_i towards A_i, so column i
    is [p_PBi × (−u_i); −u_i]; it equals −Aᵀ re-expressed in W."""
    _, _, u_W, p_PB_W = cable_vectors(robot, X_WP)
    f = -u_W
    return np.vstack([np.cross(p_PB_W, f).T, f.T])


def gravity_wrench(
    robot: Robot, X_WP: RigidTransform, gravity_W=GRAVITY_W
) -> np.ndarray:
    """Gravity's wrench [torque; force] about P's origin, in W."""
    f = robot.mass * np.asarray(gravity_W)
    p_PScm_W = X_WP.rotation().matrix() @ robot.p_PScm
    return np.concatenate([np.cross(p_PScm_W, f), f])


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
