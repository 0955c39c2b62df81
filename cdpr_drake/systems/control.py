"""The control blocks of paper Fig. 4: VisualServoLaw, Adjoint, CableJacobian
and PoseEstimator; and two servo laws that can take the VisualServoLaw's
place, IbvsLaw and PbvsLaw (the scenario's servo.law).

Twist order. Every twist on a port is a Drake spatial velocity [ω; v]. The
paper's (and ViSP's) [v; ω] appears only inside VisualServoLaw, which computes
eq. 2 in that order and converts its output once; `TWIST_SWAP` is the matrix
of that conversion, for code that works with matrices (e.g. systems/stability.py).

Timing. VisualServoLaw and PoseEstimator are discrete (the 25 Hz controller)
and hold their outputs in discrete state between updates; Adjoint and
CableJacobian are stateless maps of their held inputs. All discrete updates at
one instant read the state from before that instant, so at update k the
PoseEstimator integrates the twist commanded at k − 1, i.e. the one that the
winches applied over the last period, and its new state is the estimate of the
pose at k.

Arithmetic. With the compiled core built (systems/cable_core.c), the
VisualServoLaw, Adjoint, CableJacobian and PoseEstimator make one call into
it per update; the numpy of cdpr_drake.model (features, control, kinematics)
stays the reference they fall back to (no core, CDPR_DRAKE_PURE_PYTHON=1, or
an input the compiled form hands back as NaN) and agree with to rounding.
"""

import dataclasses
import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.common.errors import (
    ConfigError,
    non_negative_number,
    one_of,
    positive_number,
)
from cdpr_drake.model.control import (
    TWIST_SWAP,
    AdaptiveGain,
    adjoint_matrix,
    quaternion_product,
    rigid_transform,
    rotation_from_theta_u,
    rotation_rows_from_quaternion,
    se3_exp_scalar,
)
from cdpr_drake.model.features import (
    IBVS_INTERACTIONS,
    drake_twist,
    ibvs_interaction_matrix,
    interaction_matrix_inverse,
    theta_u,
)
from cdpr_drake.model.kinematics import jacobian
from cdpr_drake.model.robot import Robot
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.plant import core_function


class VisualServoLaw(DiscreteLeafSystem):
    """The 2½D visual servoing law, eq. 2. Discrete, period `period` (25 Hz).

    Input ports:
      features (6): s = [p_CdC, x_o, y_o, θu_z].
      depth (1): Z, depth of the target centre in C, m.
      theta_u_CdC (3): θu of R_CdC.
      visible (1): 1.0 if the target was detected, else 0.0.
    Output port:
      V_C_C (6): commanded camera twist [ω; v] in C (Drake order), held.

    At each update, with e = s − s* and L̂_s built from the current features
    (x, y from s, Z from depth, R_CdC from theta_u_CdC):

      v_c = −λ L̂_s⁻¹ e           (eq. 2, paper order [v; ω])
      V_C_C = [ω; v] of v_c       (the one place where the order changes)

    λ is lambda_gain, or λ(‖e‖) of `adaptive` (an AdaptiveGain) when given,
    which then replaces lambda_gain. While the target is not visible the
    output is zero, which stops the winches (Fig. 4 has no other fallback).

    `offset` delays the updates to t = offset + k · period, to model the
    processing latency after the camera's exposure (assembly/closed_loop.py, "Timing").

    The twist is computed from the inputs at the update and held in discrete
    state, so the output has no direct feedthrough: this is the sampled
    controller, and it breaks the camera → controller → plant loop. The state
    starts at zero, so the output is zero until the first update (t = 0).
    """

    def __init__(
        self,
        period: float,
        lambda_gain: float,
        s_desired,
        adaptive: AdaptiveGain | None = None,
        offset: float = 0.0,
    ):
        super().__init__()
        self._period = positive_number(period, "period")
        self._offset = non_negative_number(offset, "offset")
        self._lambda = positive_number(lambda_gain, "lambda_gain")
        s_star = np.asarray(s_desired, dtype=float)
        if s_star.shape != (6,) or not np.all(np.isfinite(s_star)):
            raise ConfigError(
                f"s_desired: expected 6 finite numbers, got {np.shape(s_desired)}"
            )
        self._s_desired = s_star
        if adaptive is not None:
            adaptive.validate()
            adaptive = dataclasses.replace(adaptive)  # a copy: no later edits
        self._adaptive = adaptive
        self._core_servo = core_function("servo_2half")
        self._twist = np.empty(6)

        self.features_input = self.DeclareVectorInputPort("features", 6)
        self.depth_input = self.DeclareVectorInputPort("depth", 1)
        self.theta_u_CdC_input = self.DeclareVectorInputPort("theta_u_CdC", 3)
        self.visible_input = self.DeclareVectorInputPort("visible", 1)
        self._V_index = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=self._offset, update=self._update
        )
        self.V_C_C_output = self.DeclareStateOutputPort("V_C_C", self._V_index)

    @property
    def period(self) -> float:
        return self._period

    @property
    def s_desired(self) -> np.ndarray:
        return self._s_desired.copy()

    def gain(self, e_norm: float) -> float:
        """λ for an error of norm e_norm."""
        if self._adaptive is None:
            return self._lambda
        return self._adaptive(e_norm)

    def camera_twist(self, s, Z, tu) -> np.ndarray:
        """V_C_C ([ω; v], Drake order) for features s, depth Z and θu(R_CdC)."""
        core = self._core_servo
        if core is not None:
            # The same L̂_s⁻¹ e in one compiled call, NaN where numpy would
            # raise or warn, which then gets the reference below.
            s = np.ascontiguousarray(s, dtype=float)
            u = self._twist
            e_norm = core(
                s, self._s_desired, float(Z), np.ascontiguousarray(tu, float), u
            )
            if math.isfinite(u[0]):
                return -self.gain(e_norm) * u  # eq. 2, already [ω; v]
        return self.camera_twist_reference(s, Z, tu)

    def camera_twist_reference(self, s, Z, tu) -> np.ndarray:
        """camera_twist by the numpy of model/features.py (the reference of
        the compiled one; they agree to rounding)."""
        s = np.asarray(s, dtype=float)
        e = s - self._s_desired
        L_s_hat_inv = interaction_matrix_inverse(
            rotation_from_theta_u(tu), s[3], s[4], Z
        )
        lam = self.gain(math.sqrt(float(e @ e)))
        v_c = -lam * (L_s_hat_inv @ e)  # eq. 2, [v; ω]
        return drake_twist(v_c)

    def _update(self, context, discrete_state):
        V = discrete_state.get_mutable_vector(self._V_index)
        if self.visible_input.Eval(context)[0] < 0.5:
            V.SetZero()
            return
        V.set_value(
            self.camera_twist(
                self.features_input.EvalBasicVector(context).value(),
                # numpy's float: a zero depth gives inf, as it always has
                self.depth_input.EvalBasicVector(context).value()[0],
                self.theta_u_CdC_input.EvalBasicVector(context).value(),
            )
        )


class _SampledLaw(DiscreteLeafSystem):
    """What IbvsLaw and PbvsLaw share with the VisualServoLaw: the period and
    offset of the updates, the gain λ or λ(‖e‖), the twist held in discrete
    state (output V_C_C, no direct feedthrough) and zero while the target is
    not visible. A subclass declares its feature inputs and `camera_twist`."""

    def __init__(self, period, lambda_gain, adaptive, offset):
        super().__init__()
        self._period = positive_number(period, "period")
        self._offset = non_negative_number(offset, "offset")
        self._lambda = positive_number(lambda_gain, "lambda_gain")
        if adaptive is not None:
            adaptive.validate()
            adaptive = dataclasses.replace(adaptive)  # a copy: no later edits
        self._adaptive = adaptive
        self.visible_input = self.DeclareVectorInputPort("visible", 1)
        self._V_index = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=self._offset, update=self._update
        )
        self.V_C_C_output = self.DeclareStateOutputPort("V_C_C", self._V_index)

    @property
    def period(self) -> float:
        return self._period

    def gain(self, e_norm: float) -> float:
        """λ for an error of norm e_norm."""
        if self._adaptive is None:
            return self._lambda
        return self._adaptive(e_norm)

    def _twist_from_inputs(self, context) -> np.ndarray:
        raise NotImplementedError

    def _update(self, context, discrete_state):
        V = discrete_state.get_mutable_vector(self._V_index)
        if self.visible_input.Eval(context)[0] < 0.5:
            V.SetZero()
            return
        V.set_value(self._twist_from_inputs(context))


class IbvsLaw(_SampledLaw):
    """Image-based visual servoing on the tag's four corners (Chaumette &
    Hutchinson, "Visual servo control, Part I", 2006). Discrete, period
    `period`.

    Input ports:
      features_ibvs (8): s = [x_1, y_1, …, x_4, y_4], the corners'
        normalised image coordinates (FeatureExtraction with law "ibvs").
      corner_depths (4): Z_i, the corners' depths in C from the tag's pose
        estimate (PnP), m.
      visible (1): 1.0 if the target was detected, else 0.0.
    Output port:
      V_C_C (6): commanded camera twist [ω; v] in C (Drake order), held.

    At each update, with e = s − s* and L̂ (8×6) the stacked point
    interaction matrices (features.ibvs_interaction_matrix),

      v_c = −λ L̂⁺ e               ([v; ω], L̂⁺ the pseudo-inverse)
      V_C_C = [ω; v] of v_c

    where L̂ is, by `interaction` (IBVS_INTERACTIONS):
      "desired": L(s*, Z*) at the goal, constant (depths_desired Z* needed);
      "current": L(s, Z) at the current features and the depths of the
                 tag's pose estimate (from E1's start this one falls into a
                 local minimum, the camera turned 93° from its goal);
      "mean":    ½ (L(s, Z) + L(s*, Z*)) (depths_desired needed).

    λ, `adaptive`, `offset`, the hold and the zero output while the target
    is not visible are as the VisualServoLaw's.
    """

    def __init__(
        self,
        period: float,
        lambda_gain: float,
        s_desired,
        adaptive: AdaptiveGain | None = None,
        offset: float = 0.0,
        *,
        interaction: str = "desired",
        depths_desired=None,
    ):
        super().__init__(period, lambda_gain, adaptive, offset)
        s_star = np.asarray(s_desired, dtype=float)
        if s_star.shape != (8,) or not np.all(np.isfinite(s_star)):
            raise ConfigError(
                f"s_desired: expected 8 finite numbers (4 corners' x, y), got "
                f"{np.shape(s_desired)}"
            )
        self._s_desired = s_star
        self._interaction = one_of(interaction, IBVS_INTERACTIONS, "interaction")
        self._L_desired = None
        if interaction != "current":
            Z_star = np.asarray(
                depths_desired if depths_desired is not None else [], dtype=float
            )
            if Z_star.shape != (4,) or not np.all(Z_star > 0.0):
                raise ConfigError(
                    f"depths_desired: expected 4 positive depths (m) for "
                    f"interaction {interaction!r}, got {np.shape(Z_star)}"
                )
            self._L_desired = ibvs_interaction_matrix(s_star, Z_star)
        self.features_input = self.DeclareVectorInputPort("features_ibvs", 8)
        self.corner_depths_input = self.DeclareVectorInputPort("corner_depths", 4)

    @property
    def s_desired(self) -> np.ndarray:
        return self._s_desired.copy()

    @property
    def interaction(self) -> str:
        return self._interaction

    def camera_twist(self, s, Z) -> np.ndarray:
        """V_C_C ([ω; v], Drake order) for the corners s (8) at depths Z (4)."""
        e = np.asarray(s, dtype=float) - self._s_desired
        if self._interaction == "desired":
            L_hat = self._L_desired
        elif self._interaction == "mean":
            L_hat = 0.5 * (ibvs_interaction_matrix(s, Z) + self._L_desired)
        else:
            L_hat = ibvs_interaction_matrix(s, Z)
        lam = self.gain(math.sqrt(float(e @ e)))
        v_c = -lam * (np.linalg.pinv(L_hat) @ e)  # [v; ω]
        return drake_twist(v_c)

    def _twist_from_inputs(self, context):
        return self.camera_twist(
            self.features_input.Eval(context), self.corner_depths_input.Eval(context)
        )


class PbvsLaw(_SampledLaw):
    """Position-based visual servoing (Chaumette & Hutchinson 2006, Part I,
    the form with s = [p_CdC; θu]). Discrete, period `period`.

    Input ports:
      X_CT (abstract RigidTransform): the tag's pose in the camera, as
        estimated (FeatureExtraction's PnP).
      visible (1): 1.0 if the target was detected, else 0.0.
    Output port:
      V_C_C (6): commanded camera twist [ω; v] in C (Drake order), held.

    At each update, with X_CdC = X_CdT · X_CT⁻¹ (X_CdT the desired tag pose),
    e = s = [p_CdC; θu(R_CdC)] (s* = 0) and L = [[R_CdC, 0], [0, L_ω]]
    (features.pbvs_interaction_matrix), v_c = −λ L⁻¹ e, which is

      v = −λ R_CdCᵀ p_CdC,   ω = −λ θu     (L_ω θu = θu)

    so the camera's origin goes to its goal on a straight line in Cd (and
    in W). λ, `adaptive`, `offset`, the hold and the zero output while the
    target is not visible are as the VisualServoLaw's.
    """

    def __init__(
        self,
        period: float,
        lambda_gain: float,
        X_CdT: RigidTransform,
        adaptive: AdaptiveGain | None = None,
        offset: float = 0.0,
    ):
        super().__init__(period, lambda_gain, adaptive, offset)
        self._X_CdT = rigid_transform(X_CdT, "X_CdT")
        self.X_CT_input = self.DeclareAbstractInputPort(
            "X_CT", AbstractValue.Make(RigidTransform())
        )

    @property
    def X_CdT(self) -> RigidTransform:
        return self._X_CdT

    def camera_twist(self, X_CT: RigidTransform) -> np.ndarray:
        """V_C_C ([ω; v], Drake order) for the tag's pose X_CT."""
        X_CdC = self._X_CdT @ X_CT.inverse()
        p_CdC = X_CdC.translation()
        R_CdC = X_CdC.rotation().matrix()
        tu = theta_u(R_CdC)
        lam = self.gain(math.sqrt(float(p_CdC @ p_CdC + tu @ tu)))
        return np.concatenate([-lam * tu, -lam * (R_CdC.T @ p_CdC)])  # [ω; v]

    def _twist_from_inputs(self, context):
        return self.camera_twist(self.X_CT_input.Eval(context))


class Adjoint(DiscreteLeafSystem):
    """Camera twist to platform twist, eq. 3–4, with the estimated (nominal)
    camera mount X_PC. Stateless, direct feedthrough.

    Input port:
      V_C_C (6): camera twist [ω; v] in C.
    Output port:
      V_P_P (6): platform twist [ω; v] in P.

    Eq. 4 in the paper's order is [v_P; ω_P] = Â_d [v_C; ω_C] with
    Â_d = [[R_PC, [p_PC]× R_PC], [0, R_PC]]. In Drake's order the same map is

      V_P_P = [[R_PC, 0], [[p_PC]× R_PC, R_PC]] V_C_C       (eq. 3)

    i.e. ω_P = R_PC ω_C and v_P = R_PC v_C + p_PC × ω_P: the twist of P when C
    moves rigidly with it.
    """

    def __init__(self, X_PC: RigidTransform):
        super().__init__()
        self._X_PC = rigid_transform(X_PC, "X_PC")
        self._A_d = np.ascontiguousarray(
            TWIST_SWAP @ adjoint_matrix(self._X_PC) @ TWIST_SWAP
        )
        self._core_matvec = core_function("matvec")
        self._V_P_P = np.empty(6)
        self.V_C_C_input = self.DeclareVectorInputPort("V_C_C", 6)
        # Recompute only when the (held) input changes, not at every
        # integrator stage of the continuous plant.
        self.V_P_P_output = self.DeclareVectorOutputPort(
            "V_P_P",
            6,
            self._calc_V_P_P,
            prerequisites_of_calc={
                self.input_port_ticket(self.V_C_C_input.get_index())
            },
        )

    @property
    def X_PC(self) -> RigidTransform:
        return self._X_PC

    def _calc_V_P_P(self, context, output):
        V_C_C = self.V_C_C_input.EvalBasicVector(context).value()
        if self._core_matvec is None:
            output.set_value(self._A_d @ V_C_C)  # eq. 3
            return
        self._core_matvec(self._A_d, V_C_C, self._V_P_P)  # eq. 3
        output.SetFromVector(self._V_P_P)


class CableJacobian(DiscreteLeafSystem):
    """Platform twist to cable velocities, eq. 5–6, with the nominal robot and
    the estimated pose. Stateless, direct feedthrough.

    Input ports:
      V_P_P (6): platform twist [ω; v] in P.
      X_WP_hat (abstract RigidTransform): estimated platform pose.
    Output port:
      cable_velocity (m): l̇ = Â V_P_P, m/s, positive lengthens.

    Â = kinematics.jacobian(robot, X_WP_hat), whose row i is
    [(b_i × u_i)ᵀ, u_iᵀ]: eq. 6 with its column blocks in Drake's order.
    """

    def __init__(self, robot: Robot):
        super().__init__()
        if not isinstance(robot, Robot):
            raise ConfigError(f"robot: expected a Robot, got {type(robot).__name__}")
        self._robot = robot
        m = robot.num_cables
        self._core_velocity = core_function("cable_velocity")
        self._p_WA = np.ascontiguousarray(robot.p_WA, dtype=float)
        self._p_PB = np.ascontiguousarray(robot.p_PB, dtype=float)
        self._l_dot = np.empty(m)
        self.V_P_P_input = self.DeclareVectorInputPort("V_P_P", 6)
        self.X_WP_hat_input = self.DeclareAbstractInputPort(
            "X_WP_hat", AbstractValue.Make(RigidTransform())
        )
        self.cable_velocity_output = self.DeclareVectorOutputPort(
            "cable_velocity",
            m,
            self._calc_cable_velocity,
            prerequisites_of_calc={
                self.input_port_ticket(self.V_P_P_input.get_index()),
                self.input_port_ticket(self.X_WP_hat_input.get_index()),
            },
        )

    def _calc_cable_velocity(self, context, output):
        X_WP_hat = self.X_WP_hat_input.Eval(context)
        V_P_P = self.V_P_P_input.EvalBasicVector(context).value()
        if self._core_velocity is None:
            A_hat = jacobian(self._robot, X_WP_hat)  # eq. 6
            output.set_value(A_hat @ V_P_P)  # eq. 5
            return
        # Eq. 5-6 in one call; GetAsMatrix34's transpose is a C-ordered view.
        M = X_WP_hat.GetAsMatrix34().T
        self._core_velocity(self._p_WA, self._p_PB, M, V_P_P, self._l_dot)
        output.SetFromVector(self._l_dot)


class PoseEstimator(DiscreteLeafSystem):
    """Coarse platform pose estimate by integrating the commanded platform
    twist from the known initial pose (paper Sec. II). Discrete, period
    `period` (25 Hz).

    Input ports:
      V_P_P (6): commanded platform twist [ω; v] in P.
      X_WP_correction (abstract RigidTransform): only if with_correction.
      correction_valid (1): only if with_correction; 1.0 to use the correction.
    Output ports:
      X_WP_hat (abstract RigidTransform): estimated pose, held.
      p_WP_hat (3): its translation, held.
      quat_WP_hat (4): its rotation as a unit quaternion (w, x, y, z), held.

    Update (T = period):

      X_WP_hat(k+1) = X_WP_hat(k) · exp(V_P_P T)

    with the exact SE(3) exponential of the body twist (`se3_exp`), so a
    constant twist gives the exact screw motion and the estimate stays on
    SE(3); the quaternion is renormalised at each step against round-off.
    When correction_valid is 1 at an update, X_WP_correction becomes the new
    estimate instead (no integration on that step: the correction is taken as
    the pose at that instant). State: quaternion (4) and translation (3), two
    discrete groups, starting at X_WP0. The outputs are the state, so there
    is no direct feedthrough.
    """

    def __init__(
        self,
        period: float,
        X_WP0: RigidTransform,
        with_correction: bool = False,
        offset: float = 0.0,
    ):
        super().__init__()
        self._period = positive_number(period, "period")
        self._offset = non_negative_number(offset, "offset")
        X_WP0 = rigid_transform(X_WP0, "X_WP0")
        q0 = X_WP0.rotation().ToQuaternion().wxyz()
        self._quat_index = self.DeclareDiscreteState(q0)
        self._p_index = self.DeclareDiscreteState(X_WP0.translation())
        self._core_step = core_function("pose_step")
        self._qp = np.empty(7)

        self.V_P_P_input = self.DeclareVectorInputPort("V_P_P", 6)
        self._with_correction = bool(with_correction)
        if self._with_correction:
            self.X_WP_correction_input = self.DeclareAbstractInputPort(
                "X_WP_correction", AbstractValue.Make(RigidTransform())
            )
            self.correction_valid_input = self.DeclareVectorInputPort(
                "correction_valid", 1
            )
        else:
            self.X_WP_correction_input = None
            self.correction_valid_input = None
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=self._offset, update=self._update
        )
        self.X_WP_hat_output = self.DeclareAbstractOutputPort(
            "X_WP_hat",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_WP_hat,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.p_WP_hat_output = self.DeclareStateOutputPort("p_WP_hat", self._p_index)
        self.quat_WP_hat_output = self.DeclareStateOutputPort(
            "quat_WP_hat", self._quat_index
        )

    @property
    def period(self) -> float:
        return self._period

    def set_pose(self, context, X_WP: RigidTransform) -> None:
        """Sets the estimate in `context` (e.g. a new initial pose)."""
        state = context.get_mutable_discrete_state()
        state.set_value(self._quat_index, X_WP.rotation().ToQuaternion().wxyz())
        state.set_value(self._p_index, X_WP.translation())

    def _update(self, context, discrete_state):
        q_state = discrete_state.get_mutable_vector(self._quat_index)
        p_state = discrete_state.get_mutable_vector(self._p_index)
        q = context.get_discrete_state(self._quat_index).get_value()
        p = context.get_discrete_state(self._p_index).get_value()
        if (
            self._with_correction
            and self.correction_valid_input.Eval(context)[0] >= 0.5
        ):
            X = self.X_WP_correction_input.Eval(context)
            q_new = X.rotation().ToQuaternion().wxyz()
            # Same rotation, but no sign jump in the logged quaternion.
            q_state.set_value(-q_new if q_new @ q < 0.0 else q_new)
            p_state.set_value(X.translation())
            return
        V_P_P = self.V_P_P_input.EvalBasicVector(context).value()
        if self._core_step is not None:
            self._core_step(q, p, V_P_P, self._period, self._qp)
            q_state.set_value(self._qp[0:4])
            p_state.set_value(self._qp[4:7])
            return
        # The reference: scalar arithmetic on Python floats, except the 3×3
        # product and the dot product (numpy's).
        dq, dp = se3_exp_scalar(V_P_P, self._period)
        q = q.tolist()
        q_new = np.array(quaternion_product(q, dq))
        q_new /= math.sqrt(float(q_new @ q_new))
        R_WP = np.array(rotation_rows_from_quaternion(q))
        q_state.set_value(q_new)
        p_state.set_value(p + R_WP @ np.array(dp))

    def _calc_X_WP_hat(self, context, output):
        q = context.get_discrete_state(self._quat_index).get_value()
        p = context.get_discrete_state(self._p_index).get_value()
        if self._core_step is not None:
            # With the compiled step: Drake's rotation of the quaternion, one
            # call (the same matrix to rounding).
            output.set_value(RigidTransform(Quaternion(q), p))
            return
        R_WP = np.array(rotation_rows_from_quaternion(q.tolist()))
        output.set_value(RigidTransform(RotationMatrix(R_WP), p))
