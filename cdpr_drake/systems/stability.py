"""The stability criterion of eq. 10 as an online block."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from cdpr_drake.model.control import adjoint_matrix, rotation_rows_from_theta_u
from cdpr_drake.model.features import (
    features_with_rotation,
    interaction_matrix_inverse_scalar,
    interaction_matrix_scalar,
    theta_u_from_rows,
)
from cdpr_drake.model.kinematics import jacobian_scalar
from cdpr_drake.model.scenario import Models, Scenario
from cdpr_drake.model.stability import stability_matrix_from_inverses, stability_min_eig
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem


class StabilityMonitor(DiscreteLeafSystem):
    """The stability criterion of eq. 10, evaluated online: the tracking
    runs' (simulation/tracking.py), whose failure rule reads Π during the run. The
    E-type runs compute the same quantities after the run from their logs
    (stability.stability_batch, in logged_signals): it feeds nothing in
    their loop, and this block cost ~13% of the E4 loop.

    Input ports:
      X_WP (RigidTransform): true platform pose (plant).
      X_WP_hat (RigidTransform): estimated pose (PoseEstimator).
      features (6), depth (1), theta_u_CdC (3): measured features.
      tension_measured (m): measured tensions, for the taut mask.
      X_WT (RigidTransform): the tag's pose, only with moving_tag=True (the
        tracking experiment); otherwise the scenario's fixed camera.X_WT.
    Output port:
      stability (2): [smallest eigenvalue of the symmetric part of Π,
        number of cables with measured tension ≥ τ_t].

    Π = L_s A_d⁻¹ A⁺ Â Â_d L̂_s⁻¹ with the true L_s, A_d, A (true features from
    the true camera pose, true mount, true robot) and the estimated ones
    (measured features, nominal mount, nominal robot at X̂_WP); rows of cables
    below τ_t are removed from A and Â (paper Sec. III). Computed only when
    evaluated.
    """

    def __init__(self, models: Models, scenario: Scenario, moving_tag: bool = False):
        super().__init__()
        self._models = models
        self._X_WT = scenario.camera.X_WT_transform()
        self._X_CdT = scenario.camera.X_CdT_transform()
        self._A_d = adjoint_matrix(models.true_X_PC)
        self._A_d_hat = adjoint_matrix(models.nominal_X_PC)
        # Constants of every evaluation, computed once.
        self._A_d_inv = np.linalg.inv(self._A_d)
        self._X_CP = models.true_X_PC.inverse()
        self._tau_t = scenario.tca.tau_threshold_N
        m = models.true_robot.num_cables
        rt = AbstractValue.Make(RigidTransform())
        self.X_WP_input = self.DeclareAbstractInputPort("X_WP", rt)
        self.X_WP_hat_input = self.DeclareAbstractInputPort("X_WP_hat", rt.Clone())
        self.features_input = self.DeclareVectorInputPort("features", 6)
        self.depth_input = self.DeclareVectorInputPort("depth", 1)
        self.theta_u_CdC_input = self.DeclareVectorInputPort("theta_u_CdC", 3)
        self.tension_measured_input = self.DeclareVectorInputPort("tension_measured", m)
        self.X_WT_input = None
        if moving_tag:
            self.X_WT_input = self.DeclareAbstractInputPort("X_WT", rt.Clone())
        self.stability_output = self.DeclareVectorOutputPort("stability", 2, self._calc)

    def criterion(
        self, X_WP, X_WP_hat, s, Z, tu, tau_m, X_WT=None
    ) -> tuple[float, int]:
        X_WT = self._X_WT if X_WT is None else X_WT
        X_CT = self._X_CP @ X_WP.inverse() @ X_WT
        # Speed, the same Π: L_s from R_CdC and its θu as
        # features_from_pose has them (not R rebuilt from θu and θu again from
        # R), L̂_s⁻¹ in closed form instead of a 6×6 inversion, A_d⁻¹ computed
        # once, and the scalar forms of L_s, L̂_s⁻¹, exp([θu]×) and A. These
        # agree with the numpy forms of the control path to ~1e-16, not bit
        # for bit, which is noise for a logged criterion (it feeds nothing).
        s_true, Z_true, _, R_CdC, tu_true = features_with_rotation(X_CT, self._X_CdT)
        L_s = interaction_matrix_scalar(R_CdC, tu_true, s_true[3], s_true[4], Z_true)
        R_hat = rotation_rows_from_theta_u(*(float(c) for c in tu))
        L_s_hat_inv = interaction_matrix_inverse_scalar(
            R_hat, theta_u_from_rows(R_hat), float(s[3]), float(s[4]), float(Z)
        )
        A = jacobian_scalar(self._models.true_robot, X_WP)
        A_hat = jacobian_scalar(self._models.nominal_robot, X_WP_hat)
        taut = np.asarray(tau_m) >= self._tau_t
        Pi = stability_matrix_from_inverses(
            L_s, self._A_d_inv, A, A_hat, self._A_d_hat, L_s_hat_inv, taut
        )
        return stability_min_eig(Pi), int(taut.sum())

    def _calc(self, context, output):
        min_eig, n_taut = self.criterion(
            self.X_WP_input.Eval(context),
            self.X_WP_hat_input.Eval(context),
            self.features_input.Eval(context),
            self.depth_input.Eval(context)[0],
            self.theta_u_CdC_input.Eval(context),
            self.tension_measured_input.Eval(context),
            None if self.X_WT_input is None else self.X_WT_input.Eval(context),
        )
        output.SetAtIndex(0, min_eig)  # SetAtIndex: cheaper than from a list
        output.SetAtIndex(1, float(n_taut))
