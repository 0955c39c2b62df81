"""Tension distribution (TDA) and a Kraus-style length correction built on it.

The TDA is the quadratic program

    minimise ‖τ − τ_ref‖²   subject to   W τ = −w_ext,   τ_lb ≤ τ ≤ τ_max,

with W the wrench matrix (6 × m, [torque; force] about P's origin in W) and
w_ext the external wrench on the platform (gravity, cdpr_drake.kinematics).
The default τ_ref is the middle of the bounds, (τ_lb + τ_max)/2, as in Pott's
closed-form TDA. On a fully-constrained robot τ_ref sets the pretension (the
null space has a positive vector); on a suspended one the null space mixes
signs and cannot raise every tension, so τ_ref matters much less there.

It is solved in closed form on the null space of W with an active-set loop:
τ = τ_p + N λ, τ_p = W⁺(−w_ext), N an orthonormal basis of ker W (from one
SVD), so the cost is ‖λ − Nᵀ τ_ref‖² + const and the bounds are linear in λ
(r = m − rank W unknowns: 2 for 8 cables). A feasible start comes from a
HiGHS LP; the primal active-set method then moves to the optimum in a few
steps, each a projection. Equilibrium holds to rounding (W τ_p = −w_ext by
the SVD, W N = 0), which an iterative QP solver would only give to its
tolerance.

Kraus et al. (ICRA 2014, the paper's ref. [13]) compare measured tensions
with the TDA's and correct the cable lengths. `TdaLengthCorrection` is its
velocity form, for a velocity-controlled robot like the paper's (Fig. 4):

    δl̇_i = −k (τ_di − τ_mi)

with the sign of eq. 11 (positive l̇ lengthens): a cable below its desired
tension is shortened, one above it lengthened. Unlike the TCA it acts in both
directions and needs the platform pose, through τ_d.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from scipy.optimize import linprog

from cdpr_drake.errors import ConfigError, finite_number
from cdpr_drake.kinematics import GRAVITY_W, gravity_wrench, wrench_matrix
from cdpr_drake.leaf_system import DiscreteLeafSystem
from cdpr_drake.robot import Robot


def _period(period) -> float:
    period = finite_number(period, "period")
    if period <= 0:
        raise ConfigError(f"period: expected a positive number, got {period}")
    return period


def _offset(offset) -> float:
    offset = finite_number(offset, "offset")
    if offset < 0:
        raise ConfigError(f"offset: expected a number ≥ 0, got {offset}")
    return offset


def _bounds(tau_lb, tau_max, m: int) -> tuple[np.ndarray, np.ndarray]:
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
    lb, ub = _bounds(tau_lb, tau_max, m)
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


class TensionDistribution(DiscreteLeafSystem):
    """The TDA at the estimated pose, discrete with period `period`.

    Input port:
      X_WP_hat (RigidTransform): the estimated platform pose.
    Output ports:
      tension_desired (m): τ_d, N, held between updates; NaN while no update
        has run or when the bounds cannot balance gravity at X̂_WP.
      feasible (1): 1.0 if the last update found tensions, else 0.0.

    Parameters: tau_lb, tau_max (N, scalars or one per cable; tau_max None:
    the robot's max_tension), tau_ref (the QP's reference, default the middle
    of the bounds), offset (s, of the periodic update).

    Output NaN rather than a held stale value when infeasible: a consumer
    then knows there is no trustworthy τ_d (TdaLengthCorrection gives 0).
    """

    def __init__(
        self,
        robot: Robot,
        period: float,
        tau_lb: float,
        tau_max: float | None = None,
        tau_ref=None,
        offset: float = 0.0,
        gravity_W=GRAVITY_W,
    ):
        super().__init__()
        self._period = _period(period)
        offset = _offset(offset)
        m = robot.num_cables
        tau_max = robot.max_tension if tau_max is None else tau_max
        self._lb, self._ub = _bounds(tau_lb, tau_max, m)
        if np.any(self._lb < 0):
            raise ConfigError("tau_lb: expected tensions ≥ 0 N (a cable cannot push)")
        self._ref = None if tau_ref is None else np.broadcast_to(tau_ref, (m,))
        self._robot = robot
        self._gravity_W = np.asarray(gravity_W, dtype=float)

        self.X_WP_hat_input = self.DeclareAbstractInputPort(
            "X_WP_hat", AbstractValue.Make(RigidTransform())
        )
        # State: [τ_d (m), feasible (1)].
        self._state = self.DeclareDiscreteState(np.r_[np.full(m, np.nan), 0.0])
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=offset, update=self._update
        )
        ticket = {self.discrete_state_ticket(self._state)}
        self.tension_desired_output = self.DeclareVectorOutputPort(
            "tension_desired", m, self._calc_tension, ticket
        )
        self.feasible_output = self.DeclareVectorOutputPort(
            "feasible", 1, self._calc_feasible, ticket
        )

    @property
    def period(self) -> float:
        return self._period

    def _update(self, context, discrete_state):
        X_WP_hat = self.X_WP_hat_input.Eval(context)
        tau = tension_distribution(
            self._robot, X_WP_hat, self._lb, self._ub, self._ref, None, self._gravity_W
        )
        x = np.full(self._lb.size + 1, np.nan)
        x[-1] = 0.0
        if tau is not None:
            x[:-1] = tau
            x[-1] = 1.0
        discrete_state.get_mutable_vector(self._state).set_value(x)

    def _calc_tension(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).value()[:-1])

    def _calc_feasible(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).value()[-1:])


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


class TdaLengthCorrection(DiscreteLeafSystem):
    """Kraus-style cable velocity correction towards the TDA's tensions,
    discrete with period `period`, held output (like TensionCorrection).

    Input ports:
      tension_measured (m): τ_m, N.
      tension_desired (m): τ_d, N (TensionDistribution).
    Output port:
      cable_velocity_correction (m): δl̇ = −k (τ_d − τ_m), m/s, held.

    Parameters: k (m/(N·s), ≥ 0), deadband (N: errors within it are left
    alone, e.g. the sensors' accuracy), max_correction (m/s; None: the
    robot's winch velocity limit), enabled (False: always zero, no event).

    Gain. On a taut cable of stiffness EA/l the loop τ̇_m = (EA/l) k (τ_d −
    τ_m) has the rate k EA/l, and sampled at `period` it stays monotone only
    if k EA/l · period < 1. The TCA's k_c = 0.04 m/(N·s) works on slack
    cables, but on ACROBOT's taut ones (EA/l ≈ 5e3 N/m at 25 Hz) that product
    is 8: take k near 0.3 l/(EA · period), ≈ 1.5e-3 m/(N·s) there.
    """

    def __init__(
        self,
        period: float,
        robot: Robot,
        k: float,
        deadband: float = 0.0,
        max_correction: float | None = None,
        enabled: bool = True,
        offset: float = 0.0,
    ):
        super().__init__()
        self._period = _period(period)
        offset = _offset(offset)
        self._k = finite_number(k, "k")
        if self._k < 0:
            raise ConfigError(f"k: expected a non-negative number, got {k}")
        self._deadband = finite_number(deadband, "deadband")
        if self._deadband < 0:
            raise ConfigError(f"deadband: expected a number ≥ 0, got {deadband}")
        if max_correction is None:
            max_correction = robot.winch.max_velocity_m_per_s
        self._max = finite_number(max_correction, "max_correction")
        if self._max <= 0:
            raise ConfigError(
                f"max_correction: expected a positive number, got {max_correction}"
            )
        self._enabled = bool(enabled)
        m = robot.num_cables

        self.tension_measured_input = self.DeclareVectorInputPort("tension_measured", m)
        self.tension_desired_input = self.DeclareVectorInputPort("tension_desired", m)
        self._correction_index = self.DeclareDiscreteState(m)
        if self._enabled:
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=self._period, offset_sec=offset, update=self._update
            )
        self.cable_velocity_correction_output = self.DeclareStateOutputPort(
            "cable_velocity_correction", self._correction_index
        )

    @property
    def period(self) -> float:
        return self._period

    @property
    def enabled(self) -> bool:
        return self._enabled

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._correction_index).set_value(
            length_correction(
                self.tension_measured_input.Eval(context),
                self.tension_desired_input.Eval(context),
                self._k,
                self._deadband,
                self._max,
            )
        )
