"""Tests of the IbvsLaw and PbvsLaw of cdpr_drake.systems.control and of the
FeatureExtraction outputs that feed them, each system on its own context
with fixed inputs: the commanded twist against the law written out with
numpy, the hold, the stop when the tag is not visible, bad input refused."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, project_tag_corners
from cdpr_drake.model.control import AdaptiveGain
from cdpr_drake.model.features import (
    corner_features,
    drake_twist,
    ibvs_interaction_matrix,
    pbvs_features,
    theta_u,
)
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.systems.control import IbvsLaw, PbvsLaw
from cdpr_drake.systems.feature_extraction import FeatureExtraction

PERIOD, LAMBDA = 0.04, 0.6
X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
X_CdT = pose_from_xyz_rxyz_deg([-0.14, 0.115, 0.35], [178, -20, 147])
P_TQ = tag_corners_T(0.08)
S_STAR, Z_STAR = corner_features(X_CdT, P_TQ)
CONFIG = CameraConfig()


def _update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def _ibvs(interaction="desired", **kw):
    law = IbvsLaw(
        PERIOD,
        LAMBDA,
        S_STAR,
        interaction=interaction,
        depths_desired=Z_STAR,
        **kw,
    )
    context = law.CreateDefaultContext()
    s, Z = corner_features(X_CT0, P_TQ)
    law.features_input.FixValue(context, s)
    law.corner_depths_input.FixValue(context, Z)
    law.visible_input.FixValue(context, [1.0])
    return law, context, s, Z


# --- IbvsLaw -------------------------------------------------------------------------


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_ibvs_law_is_minus_lambda_l_plus_e(interaction):
    law, context, s, Z = _ibvs(interaction)
    assert law.interaction == interaction
    L = ibvs_interaction_matrix(s, Z)
    L_star = ibvs_interaction_matrix(S_STAR, Z_STAR)
    L_hat = {"current": L, "desired": L_star, "mean": 0.5 * (L + L_star)}
    expected = drake_twist(-LAMBDA * np.linalg.pinv(L_hat[interaction]) @ (s - S_STAR))
    np.testing.assert_array_equal(law.V_C_C_output.Eval(context), np.zeros(6))
    _update(law, context)
    np.testing.assert_allclose(law.V_C_C_output.Eval(context), expected, atol=1e-14)
    # Held: a new input changes nothing until the next update.
    law.features_input.FixValue(context, S_STAR)
    np.testing.assert_allclose(law.V_C_C_output.Eval(context), expected, atol=1e-14)
    _update(law, context)
    np.testing.assert_allclose(law.V_C_C_output.Eval(context), np.zeros(6), atol=1e-15)


def test_ibvs_law_moves_the_corners_towards_the_goal():
    """The first-order change of s under the commanded twist, L V, points
    against e (eq. ė = −λ L L̂⁺ e with L̂ = L: e decreases)."""
    law, context, s, Z = _ibvs("current")
    _update(law, context)
    V = law.V_C_C_output.Eval(context)
    s_dot = ibvs_interaction_matrix(s, Z) @ np.concatenate([V[3:], V[:3]])
    assert s_dot @ (s - S_STAR) < 0.0


def test_ibvs_law_stops_when_the_tag_is_not_visible():
    law, context, _, _ = _ibvs()
    _update(law, context)
    law.visible_input.FixValue(context, [0.0])
    _update(law, context)
    np.testing.assert_array_equal(law.V_C_C_output.Eval(context), np.zeros(6))


def test_ibvs_law_adaptive_gain_and_ports():
    adaptive = AdaptiveGain(gain_at_zero=2.0, gain_at_infinity=0.4, slope_at_zero=30.0)
    law, context, s, Z = _ibvs(adaptive=adaptive)
    e = s - S_STAR
    assert law.gain(np.linalg.norm(e)) == adaptive(np.linalg.norm(e))
    assert not law.HasAnyDirectFeedthrough()
    for name in ("features_ibvs", "corner_depths", "visible"):
        assert law.HasInputPort(name)
    assert law.period == PERIOD


def test_ibvs_law_refuses_bad_input():
    with pytest.raises(ConfigError, match="s_desired"):
        IbvsLaw(PERIOD, LAMBDA, S_STAR[:6], interaction="current")
    with pytest.raises(ConfigError, match="depths_desired"):
        IbvsLaw(PERIOD, LAMBDA, S_STAR)  # "desired" needs Z*
    with pytest.raises(ConfigError, match="depths_desired"):
        IbvsLaw(PERIOD, LAMBDA, S_STAR, interaction="mean", depths_desired=-Z_STAR)
    with pytest.raises(ConfigError, match="interaction"):
        IbvsLaw(PERIOD, LAMBDA, S_STAR, interaction="goal", depths_desired=Z_STAR)
    with pytest.raises(ConfigError, match="lambda_gain"):
        IbvsLaw(PERIOD, 0.0, S_STAR, interaction="current")


# --- PbvsLaw -------------------------------------------------------------------------


def _pbvs(X_CT, **kw):
    law = PbvsLaw(PERIOD, LAMBDA, X_CdT, **kw)
    context = law.CreateDefaultContext()
    law.X_CT_input.FixValue(context, X_CT)
    law.visible_input.FixValue(context, [1.0])
    return law, context


def test_pbvs_law_is_minus_lambda_l_inverse_e():
    law, context = _pbvs(X_CT0)
    _update(law, context)
    X_CdC = X_CdT @ X_CT0.inverse()
    R = X_CdC.rotation().matrix()
    e = pbvs_features(X_CT0, X_CdT)
    # [v; ω] = −λ [Rᵀ p_CdC; θu], in Drake's order [ω; v].
    expected = np.concatenate([-LAMBDA * theta_u(R), -LAMBDA * R.T @ e[:3]])
    np.testing.assert_allclose(law.V_C_C_output.Eval(context), expected, atol=1e-15)
    assert law.X_CdT.IsExactlyEqualTo(X_CdT)


def test_pbvs_law_moves_the_camera_straight_to_its_goal():
    """The commanded translation, seen in Cd, points from the camera's
    position p_CdC straight at the goal (the origin of Cd)."""
    law, context = _pbvs(X_CT0)
    _update(law, context)
    V = law.V_C_C_output.Eval(context)
    X_CdC = X_CdT @ X_CT0.inverse()
    v_Cd = X_CdC.rotation().matrix() @ V[3:]
    p = X_CdC.translation()
    np.testing.assert_allclose(np.cross(v_Cd, p), np.zeros(3), atol=1e-15)
    assert v_Cd @ p < 0.0


def test_pbvs_law_at_the_goal_and_without_the_tag():
    law, context = _pbvs(X_CdT)
    _update(law, context)
    np.testing.assert_allclose(law.V_C_C_output.Eval(context), np.zeros(6), atol=1e-15)
    law, context = _pbvs(X_CT0)
    law.visible_input.FixValue(context, [0.0])
    _update(law, context)
    np.testing.assert_array_equal(law.V_C_C_output.Eval(context), np.zeros(6))


def test_pbvs_law_refuses_bad_input():
    with pytest.raises(ConfigError, match="X_CdT"):
        PbvsLaw(PERIOD, LAMBDA, np.eye(4))
    with pytest.raises(ConfigError, match="period"):
        PbvsLaw(0.0, LAMBDA, X_CdT)


# --- the FeatureExtraction outputs they read -----------------------------------------


def _fe(law, X_CT, visible=1.0):
    fe = FeatureExtraction(CONFIG, law=law)
    context = fe.CreateDefaultContext()
    uv, _ = project_tag_corners(X_CT, CONFIG.K(), CONFIG.tag_size_m)
    fe.corners_input.FixValue(context, uv.reshape(-1))
    fe.corners_visible_input.FixValue(context, [visible])
    return fe, context


def test_feature_extraction_for_ibvs():
    X_CT = pose_from_xyz_rxyz_deg([0.02, -0.03, 0.3], [170.0, 5.0, 20.0])
    fe, context = _fe("ibvs", X_CT)
    X_CdT_config = CONFIG.X_CdT_transform()
    # Before the first detection: the goal's corners.
    s0, Z0 = corner_features(X_CdT_config, fe.p_TQ)
    np.testing.assert_allclose(fe.features_ibvs_output.Eval(context), s0, atol=1e-15)
    np.testing.assert_allclose(fe.corner_depths_output.Eval(context), Z0, atol=1e-15)
    _update(fe, context)
    s, Z = corner_features(X_CT, fe.p_TQ)
    # The corners are the measured ones (exact here), the depths the PnP's.
    np.testing.assert_allclose(fe.features_ibvs_output.Eval(context), s, atol=1e-13)
    np.testing.assert_allclose(fe.corner_depths_output.Eval(context), Z, atol=1e-9)
    # Pixel noise reaches features_ibvs as K⁻¹ of the pixels, not the PnP's.
    uv, _ = project_tag_corners(X_CT, CONFIG.K(), CONFIG.tag_size_m)
    uv[0, 0] += 2.0
    fe.corners_input.FixValue(context, uv.reshape(-1))
    _update(fe, context)
    ds = fe.features_ibvs_output.Eval(context) - s
    assert ds[0] == pytest.approx(2.0 / CONFIG.intrinsics.fx, abs=1e-12)
    np.testing.assert_allclose(ds[1:], 0.0, atol=1e-13)
    assert fe.features_pbvs_output is None and not fe.HasOutputPort("features_pbvs")


def test_feature_extraction_for_pbvs_and_2_5d():
    X_CT = pose_from_xyz_rxyz_deg([0.02, -0.03, 0.3], [170.0, 5.0, 20.0])
    fe, context = _fe("pbvs", X_CT)
    np.testing.assert_allclose(
        fe.features_pbvs_output.Eval(context), np.zeros(6), atol=1e-15
    )
    _update(fe, context)
    expected = pbvs_features(X_CT, CONFIG.X_CdT_transform())
    np.testing.assert_allclose(
        fe.features_pbvs_output.Eval(context), expected, atol=1e-9
    )
    assert not fe.HasOutputPort("features_ibvs")
    plain = FeatureExtraction(CONFIG)
    for name in ("features_ibvs", "corner_depths", "features_pbvs"):
        assert not plain.HasOutputPort(name)
    with pytest.raises(ConfigError, match="law"):
        FeatureExtraction(CONFIG, law="ibvs2")


def test_a_law_of_the_caller_reads_the_outputs_it_names():
    """A user's law declares the inputs it reads by their names; nothing
    else is needed for add_servo_loop to connect them."""

    class CornersLaw(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("features_ibvs", 8)
            self.DeclareAbstractInputPort("X_CT", AbstractValue.Make(RigidTransform()))
            self.DeclareVectorOutputPort("V_C_C", 6, lambda c, o: o.SetZero())

    fe = FeatureExtraction(CONFIG, law="ibvs")
    law = CornersLaw()
    for i in range(law.num_input_ports()):
        name = law.get_input_port(i).get_name()
        assert fe.HasOutputPort(name), name
