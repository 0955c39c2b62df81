"""Tension distribution: the tensions that hold the platform, within bounds and
closest to a reference, and the Kraus-style length correction."""

import numpy as np
from pydrake.math import RigidTransform
from scipy.optimize import linprog

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import GRAVITY_W, gravity_wrench, wrench_matrix
from cdpr_drake.model.robot import Robot


def tension_bounds(tau_lb, tau_max, m: int) -> tuple[np.ndarray, np.ndarray]:
    lb = np.broadcast_to(np.asarray(tau_lb, dtype=float), (m,)).copy()
    ub = np.broadcast_to(np.asarray(tau_max, dtype=float), (m,)).copy()
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        raise ConfigError("tau_lb, tau_max: expected finite tensions")
    if np.any(ub < lb):
        raise ConfigError("tau_max: expected at least tau_lb for every cable")
    return lb, ub


def _project_onto_polytope(lam_ref, A, c, lam0, max_iterations):
    """argmin ½‖λ − λ_ref‖² subject to A λ ≤ c, from a feasible λ0, by the
    primal active-set method (Nocedal & Wright, Alg. 16.3; Hessian I)."""
    lam = lam0.copy()
    scale = max(1.0, float(np.abs(c).max(initial=0.0)), float(np.abs(lam_ref).max()))
    tol = 1e-12 * scale
    working: list[int] = []
    for _ in range(max_iterations):
        g = lam - lam_ref
        if working:
            A_w = A[working]
            # Step in the null space of the working constraints.
            _, s, Vt = np.linalg.svd(A_w)
            Z = Vt[int(np.sum(s > 1e-12 * s[0])) :].T
            p = -Z @ (Z.T @ g)
        else:
            p = -g
        if np.linalg.norm(p) <= tol:
            if not working:
                return lam
            # KKT: g + A_wᵀ μ = 0; every μ ≥ 0 at the optimum.
            mu = np.linalg.lstsq(A[working].T, -g, rcond=None)[0]
            j = int(np.argmin(mu))
            if mu[j] >= -1e-10 * scale:
                return lam
            working.pop(j)
            continue
        alpha, blocking = 1.0, None
        Ap = A @ p
        slack = c - A @ lam
        for i in np.flatnonzero(Ap > tol):
            if i not in working and slack[i] / Ap[i] < alpha:
                alpha, blocking = max(0.0, slack[i] / Ap[i]), int(i)
        lam = lam + alpha * p
        if blocking is not None:
            working.append(blocking)
    raise RuntimeError("tension distribution: the active-set loop did not converge")


def distribute_tensions(
    W, w_ext, tau_lb, tau_max, tau_ref=None, max_iterations: int = 100
):
    """The TDA's tensions: argmin ‖τ − τ_ref‖² subject to W τ = −w_ext and
    τ_lb ≤ τ ≤ τ_max (scalars or one per cable), or None if no tensions in
    the bounds balance w_ext. τ_ref defaults to (τ_lb + τ_max)/2."""
    W = np.asarray(W, dtype=float)
    b = -np.asarray(w_ext, dtype=float)
    m = W.shape[1]
    lb, ub = tension_bounds(tau_lb, tau_max, m)
    ref = (lb + ub) / 2 if tau_ref is None else np.asarray(tau_ref, float)
    ref = np.broadcast_to(ref, (m,))
    U, s, Vt = np.linalg.svd(W)
    rank = int(np.sum(s > 1e-10 * max(s[0], 1e-300)))
    tau_p = Vt[:rank].T @ ((U[:, :rank].T @ b) / s[:rank])
    if np.linalg.norm(W @ tau_p - b) > 1e-9 * max(1.0, np.linalg.norm(b)):
        return None  # w_ext is not in the range of W (e.g. a point mass's torque)
    N = Vt[rank:].T  # (m, r), orthonormal, W N = 0
    if N.shape[1] == 0:
        return tau_p if np.all((tau_p >= lb - 1e-9) & (tau_p <= ub + 1e-9)) else None
    # The bounds lb ≤ τ_p + N λ ≤ ub as A λ ≤ c.
    A = np.vstack([N, -N])
    c = np.concatenate([ub - tau_p, tau_p - lb])
    lam_ref = N.T @ (ref - tau_p)
    if np.all(A @ lam_ref <= c):
        return tau_p + N @ lam_ref  # no bound is active: the closed form
    # A start strictly inside the bounds where there is room: HiGHS meets
    # bounds only to its tolerance (~1e-7), and the active-set loop keeps
    # whatever feasibility it starts from.
    margin = np.minimum(1e-6 * max(1.0, float(np.abs(ub).max())), (ub - lb) / 4)
    start = None
    for shrink in (np.concatenate([margin, margin]), 0.0):
        res = linprog(
            np.zeros(N.shape[1]),
            A_ub=A,
            b_ub=c - shrink,
            bounds=(None, None),
            method="highs",
        )
        if res.status == 0:
            start = res.x
            break
    if start is None:
        return None
    lam = _project_onto_polytope(lam_ref, A, c, start, max_iterations)
    # Clip only the rounding (~1e-15 N) off the active bounds.
    return np.clip(tau_p + N @ lam, lb, ub)


def tension_distribution(
    robot: Robot,
    X_WP: RigidTransform,
    tau_lb: float,
    tau_max: float | None = None,
    tau_ref=None,
    w_ext=None,
    gravity_W=GRAVITY_W,
):
    """The TDA at pose X_WP: tensions that balance gravity (plus the wrench
    w_ext, [torque; force] about P's origin in W, if given), or None.
    tau_max defaults to the robot's max_tension."""
    tau_max = robot.max_tension if tau_max is None else tau_max
    w = gravity_wrench(robot, X_WP, gravity_W)
    if w_ext is not None:
        w = w + np.asarray(w_ext, dtype=float)
    return distribute_tensions(wrench_matrix(robot, X_WP), w, tau_lb, tau_max, tau_ref)


def length_correction(
    tension_measured,
    tension_desired,
    k: float,
    deadband: float = 0.0,
    max_correction: float | None = None,
):
    """δl̇ = −k (τ_d − τ_m) per cable, m/s, as a new array (sign of eq. 11:
    a cable below τ_d is shortened). Errors within ±deadband give 0, the
    result is clipped to ±max_correction, and a non-finite τ_m or τ_d (a
    failed sensor, an infeasible TDA) gives 0."""
    tau_m = np.asarray(tension_measured, dtype=float)
    tau_d = np.asarray(tension_desired, dtype=float)
    error = tau_d - tau_m
    act = np.isfinite(error) & (np.abs(error) > deadband)
    delta_l_dot = np.zeros_like(error)
    delta_l_dot[act] = -k * error[act]
    if max_correction is not None:
        np.clip(delta_l_dot, -max_correction, max_correction, out=delta_l_dot)
    return delta_l_dot
