"""The true camera as built (GeometricCamera with a model.lens.CameraLens):
its intrinsics and Brown–Conrady distortion against OpenCV's projectPoints,
the ideal lens equal to the pinhole, and the latency jitter's frame as the
pose moved back along the twist. Each on the camera's own context."""

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform

from cdpr_drake.model.camera import CameraConfig
from cdpr_drake.model.lens import CameraLens, distort
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.model.tag import tag_corners_T
from cdpr_drake.systems.camera import GeometricCamera

CONFIG = CameraConfig()
X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])


def _corners(camera, X_WP, V_WP_W=None, t=0.0):
    context = camera.CreateDefaultContext()
    context.SetTime(t)
    camera.X_WP_input.FixValue(context, X_WP)
    if camera.V_WP_W_input is not None:
        camera.V_WP_W_input.FixValue(context, np.asarray(V_WP_W, dtype=float))
    camera.ExecuteInitializationEvents(context)
    return camera.corners_output.Eval(context).reshape(
        4, 2
    ), camera.visible_output.Eval(context)[0]


def _lens(distortion=(0.0, 0.0, 0.0, 0.0), jitter=0.0):
    return CameraLens(
        focal_scale=np.array([1.01, 0.995]),
        principal_point_px=np.array([2.0, -1.5]),
        distortion=np.array(distortion, dtype=float),
        latency_jitter_s=jitter,
    )


def test_an_ideal_lens_is_the_pinhole():
    ideal = CameraLens(np.ones(2), np.zeros(2), np.zeros(4))
    a, va = _corners(GeometricCamera(CONFIG), X_WP0)
    b, vb = _corners(GeometricCamera(CONFIG, lens=ideal), X_WP0)
    assert va == vb == 1.0
    np.testing.assert_allclose(b, a, atol=1e-12)


def test_intrinsics_and_distortion_match_opencv():
    lens = _lens(distortion=(-0.12, 0.03, 0.002, -0.001))
    corners, visible = _corners(GeometricCamera(CONFIG, lens=lens), X_WP0)
    assert visible == 1.0
    X_CT = (X_WP0 @ CONFIG.X_PC_transform()).inverse() @ CONFIG.X_WT_transform()
    p_CQ = X_CT.multiply(tag_corners_T(CONFIG.tag_size_m).T).T
    fx, fy, cx, cy = lens.intrinsics(CONFIG.K())
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(p_CQ, np.zeros(3), np.zeros(3), K, lens.distortion)
    np.testing.assert_allclose(corners, uv.reshape(4, 2), atol=1e-9)
    # The nominal pinhole sees them elsewhere: the error the servo meets.
    pinhole, _ = _corners(GeometricCamera(CONFIG), X_WP0)
    assert np.max(np.abs(corners - pinhole)) > 1.0


def test_distortion_is_brown_conrady():
    x, y = 0.3, -0.2
    r2 = x * x + y * y
    k1, k2, p1, p2 = 0.1, -0.05, 0.01, 0.02
    x_d, y_d = distort(x, y, k1, k2, p1, p2)
    radial = 1 + k1 * r2 + k2 * r2**2
    assert x_d == pytest.approx(x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x))
    assert y_d == pytest.approx(y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)
    assert distort(x, y, 0, 0, 0, 0) == (x, y)


def test_latency_jitter_shows_an_older_pose():
    """A platform moving at v: each frame shows it δ_k ∈ [0, jitter] earlier,
    δ_k drawn from (seed, k, 1); the lens needs the twist as an input."""
    jitter = 0.01
    camera = GeometricCamera(CONFIG, lens=_lens(jitter=jitter))
    assert camera.V_WP_W_input is not None
    assert GeometricCamera(CONFIG, lens=_lens()).V_WP_W_input is None
    v = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.1])
    still = GeometricCamera(CONFIG, lens=_lens())
    delays = []
    for k in range(5):
        t = k * CONFIG.period_s
        seen, _ = _corners(camera, X_WP0, v, t=t)
        delay = np.random.default_rng([CONFIG.seed, k, 1]).uniform(0, jitter)
        delays.append(delay)
        X_then = RigidTransform(X_WP0.rotation(), X_WP0.translation() - delay * v[3:])
        expected, _ = _corners(still, X_then)
        np.testing.assert_allclose(seen, expected, atol=1e-9)
    assert 0.0 <= min(delays) < max(delays) <= jitter
