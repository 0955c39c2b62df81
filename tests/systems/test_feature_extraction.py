"""Tests of FeatureExtraction in geometric mode (corners in, no rendering).
The rendered-image path is tested in test_camera.py."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, project_tag_corners
from cdpr_drake.model.features import features_from_pose, theta_u
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.systems.camera import GeometricCamera
from cdpr_drake.systems.feature_extraction import (
    FeatureExtraction,
    tag_pose_from_corners,
)

CONFIG = CameraConfig()
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
X_CT_TRUE = (X_WP0 @ CONFIG.X_PC_transform()).inverse() @ CONFIG.X_WT_transform()
PORTS = ("features", "depth", "theta_u_CdC", "image_point", "visible")


def _update(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def _outputs(system, context):
    out = {name: system.GetOutputPort(name).Eval(context) for name in PORTS}
    out["X_CT"] = system.GetOutputPort("X_CT").Eval(context)
    return out


def _fe_with_corners(corners_px, visible=1.0):
    fe = FeatureExtraction(CONFIG)
    context = fe.CreateDefaultContext()
    fe.corners_input.FixValue(context, np.asarray(corners_px).reshape(-1))
    fe.corners_visible_input.FixValue(context, [visible])
    return fe, context


def test_ports_and_no_direct_feedthrough():
    fe = FeatureExtraction(CONFIG)
    assert fe.source == "corners"
    for name in (*PORTS, "X_CT"):
        assert fe.HasOutputPort(name)
    assert not fe.HasAnyDirectFeedthrough()
    assert FeatureExtraction(CONFIG, source="image").HasInputPort("rgb_image")
    with pytest.raises(ConfigError, match="source"):
        FeatureExtraction(CONFIG, source="lidar")


def test_initial_outputs_are_the_goal_and_not_visible():
    fe, context = _fe_with_corners(np.zeros(8), visible=0.0)
    out = _outputs(fe, context)
    s_star, Z_star, _ = features_from_pose(
        CONFIG.X_CdT_transform(), CONFIG.X_CdT_transform()
    )
    np.testing.assert_allclose(out["features"], s_star, atol=1e-12)
    assert out["depth"][0] == pytest.approx(Z_star)
    assert out["visible"][0] == 0.0


def test_recovers_X_CT_from_noiseless_corners():
    uv, _ = project_tag_corners(X_CT_TRUE, CONFIG.K(), CONFIG.tag_size_m)
    fe, context = _fe_with_corners(uv)
    _update(fe, context)
    out = _outputs(fe, context)
    X_CT = out["X_CT"]
    np.testing.assert_allclose(X_CT.translation(), X_CT_TRUE.translation(), atol=1e-6)
    dth = theta_u(X_CT_TRUE.rotation().inverse() @ X_CT.rotation())
    assert np.linalg.norm(dth) < 1e-6
    s, Z, tu = features_from_pose(X_CT_TRUE, CONFIG.X_CdT_transform())
    np.testing.assert_allclose(out["features"], s, atol=1e-6)
    np.testing.assert_allclose(out["depth"], [Z], atol=1e-6)
    np.testing.assert_allclose(out["theta_u_CdC"], tu, atol=1e-6)
    np.testing.assert_allclose(out["image_point"], s[3:5], atol=1e-9)
    assert out["visible"][0] == 1.0


def test_pnp_alone_matches_the_paper_initial_pose():
    X_CT0 = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165, 10, 179])
    uv, _ = project_tag_corners(X_CT0, CONFIG.K(), CONFIG.tag_size_m)
    X_CT = tag_pose_from_corners(uv, CONFIG.K(), CONFIG.tag_size_m)
    np.testing.assert_allclose(X_CT.GetAsMatrix34(), X_CT0.GetAsMatrix34(), atol=1e-7)


def test_lost_tag_holds_the_features_and_clears_visible():
    uv, _ = project_tag_corners(X_CT_TRUE, CONFIG.K(), CONFIG.tag_size_m)
    fe, context = _fe_with_corners(uv)
    _update(fe, context)
    before = _outputs(fe, context)
    # The camera reports the tag lost; its corners input is garbage.
    fe.corners_input.FixValue(context, np.full(8, 1e9))
    fe.corners_visible_input.FixValue(context, [0.0])
    _update(fe, context)
    after = _outputs(fe, context)
    assert after["visible"][0] == 0.0
    for name in ("features", "depth", "theta_u_CdC", "image_point"):
        np.testing.assert_array_equal(after[name], before[name])
    np.testing.assert_array_equal(
        after["X_CT"].GetAsMatrix34(), before["X_CT"].GetAsMatrix34()
    )


class MovingPlatform(LeafSystem):
    """X_WP(t) = X_WP0 moved by v·t in W."""

    def __init__(self, v_W):
        super().__init__()
        self.v_W = np.asarray(v_W, dtype=float)
        self.DeclareAbstractOutputPort(
            "X_WP", lambda: AbstractValue.Make(RigidTransform()), self._calc
        )

    def X_WP(self, t):
        return RigidTransform(self.v_W * t) @ X_WP0

    def _calc(self, context, output):
        output.set_value(self.X_WP(context.get_time()))


def test_in_a_diagram_with_the_geometric_camera():
    """Camera → FeatureExtraction at 25 Hz: the features are those of the
    true pose at the last tick (the camera's frame is taken before
    FeatureExtraction's update of the same tick)."""
    builder = DiagramBuilder()
    platform = builder.AddSystem(MovingPlatform([0.05, -0.02, 0.01]))
    camera = builder.AddNamedSystem("camera", GeometricCamera(CONFIG))
    fe = builder.AddNamedSystem("feature_extraction", FeatureExtraction(CONFIG))
    builder.Connect(platform.get_output_port(), camera.X_WP_input)
    builder.Connect(camera.corners_output, fe.corners_input)
    builder.Connect(camera.visible_output, fe.corners_visible_input)
    simulator = Simulator(builder.Build())
    context = fe.GetMyContextFromRoot(simulator.get_context())
    simulator.Initialize()
    assert fe.visible_output.Eval(context)[0] == 1.0
    simulator.AdvanceTo(0.1)  # last tick at t = 0.08
    X_CT = (platform.X_WP(0.08) @ CONFIG.X_PC_transform()).inverse() @ (
        CONFIG.X_WT_transform()
    )
    s, _, _ = features_from_pose(X_CT, CONFIG.X_CdT_transform())
    np.testing.assert_allclose(fe.features_output.Eval(context), s, atol=1e-6)


def test_offset_delays_the_update():
    fe = FeatureExtraction(CONFIG, offset=0.01)
    attribute = fe.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attribute.period_sec() == CONFIG.period_s
    assert attribute.offset_sec() == 0.01
    with pytest.raises(ConfigError, match="offset"):
        FeatureExtraction(CONFIG, offset=-1.0)
