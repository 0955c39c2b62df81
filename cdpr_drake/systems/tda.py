"""Tension distribution (TDA) and a Kraus-style length correction built on it.

The TDA is the quadratic program

    minimise ‖τ − τ_ref‖²   subject to   W τ = −w_ext,   τ_lb ≤ τ ≤ τ_max,

with W the wrench matrix (6 × m, [torque; force] about P's origin in W) and
w_ext the external wrench on the platform (gravity, cdpr_drake.model.kinematics).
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

from cdpr_drake.common.errors import (
    ConfigError,
    non_negative_number,
    positive_number,
)
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.tda import length_correction, tension_bounds, tension_distribution
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem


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
        self._period = positive_number(period, "period")
        offset = non_negative_number(offset, "offset")
        m = robot.num_cables
        tau_max = robot.max_tension if tau_max is None else tau_max
        self._lb, self._ub = tension_bounds(tau_lb, tau_max, m)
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
        self._period = positive_number(period, "period")
        offset = non_negative_number(offset, "offset")
        self._k = non_negative_number(k, "k")
        self._deadband = non_negative_number(deadband, "deadband")
        if max_correction is None:
            max_correction = robot.winch.max_velocity_m_per_s
        self._max = positive_number(max_correction, "max_correction")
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
