"""Tests of analysis/fit_camera_mount.py and of the CameraConfig defaults it
produced."""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from scipy.spatial.transform import Rotation, Slerp

from analysis.fit_camera_mount import (
    X_WP0,
    X_WPd,
    fit,
    ideal_servo_path,
    main,
    path_margin_px,
    pose_errors,
)
from cdpr_drake.model.camera import CameraConfig, tag_in_view
from cdpr_drake.model.features import features_from_pose, theta_u

CONFIG = CameraConfig()


def _check_residuals(X_PC, X_WT):
    (dp0, dth0, do0), (dpd, dthd, dod) = pose_errors(X_PC, X_WT)
    # The residuals that the fit achieves (see the script's docstring).
    assert np.linalg.norm(dp0) < 0.7e-3 and np.linalg.norm(dpd) < 0.9e-3
    assert np.degrees(np.linalg.norm(dth0)) < 3.2
    assert np.degrees(np.linalg.norm(dthd)) < 3.9
    assert np.linalg.norm(do0) < 0.004 and np.linalg.norm(dod) < 0.008


def test_defaults_reproduce_the_paper_values():
    _check_residuals(CONFIG.X_PC_transform(), CONFIG.X_WT_transform())


def test_defaults_are_physical():
    X_PC = CONFIG.X_PC_transform()
    p_PC = X_PC.translation()
    assert -0.06 < p_PC[2] < -0.035  # below the platform's bottom face
    assert np.linalg.norm(p_PC[:2]) < 0.2  # on a bracket at a corner
    z_C_P = X_PC.rotation().matrix()[:, 2]
    assert np.degrees(np.arccos(-z_C_P[2])) < 3.0  # optical axis down
    X_WT = CONFIG.X_WT_transform()
    assert X_WT.translation()[2] == 0.0  # on the floor
    np.testing.assert_allclose(X_WT.rotation().matrix()[:, 2], [0, 0, 1], atol=1e-12)


def test_the_fit_reproduces_the_defaults():
    X_PC, X_WT, _ = fit(starts=3)
    _check_residuals(X_PC, X_WT)
    np.testing.assert_allclose(
        X_PC.translation(), CONFIG.X_PC_transform().translation(), atol=2e-4
    )
    np.testing.assert_allclose(
        X_WT.translation(), CONFIG.X_WT_transform().translation(), atol=2e-4
    )
    dth = theta_u(X_PC.rotation().inverse() @ CONFIG.X_PC_transform().rotation())
    assert np.degrees(np.linalg.norm(dth)) < 0.02


def test_tag_stays_in_view_along_the_ideal_servo_path():
    """Along ideal 2½D VS from X_WP0 (E1 with a perfect model) every corner
    stays at least 40 px inside the image; the tag centre moves on a straight
    image line from o0 to o*, and the path ends at the desired tag pose."""
    assert path_margin_px(CONFIG) > 40.0
    path = ideal_servo_path(
        X_WP0 @ CONFIG.X_PC_transform(),
        CONFIG.X_WT_transform(),
        CONFIG.X_CdT_transform(),
    )
    o = []
    for X_WC in path:
        p = (X_WC.inverse() @ CONFIG.X_WT_transform()).translation()
        o.append(p[:2] / p[2])
    o = np.array(o)
    d = (o[-1] - o[0]) / np.linalg.norm(o[-1] - o[0])
    off_line = (o - o[0]) @ np.array([-d[1], d[0]])
    assert np.max(np.abs(off_line)) < 0.01  # Euler steps of dτ = 0.02
    s_end = features_from_pose(
        path[-1].inverse() @ CONFIG.X_WT_transform(), CONFIG.X_CdT_transform()
    )[0]
    np.testing.assert_allclose(s_end[:3], 0.0, atol=1e-3)
    # X_CdT is the model's X_CT at X_WP*, so the platform ends there.
    X_WP_end = path[-1] @ CONFIG.X_PC_transform().inverse()
    assert np.linalg.norm(X_WP_end.translation() - X_WPd.translation()) < 1e-3
    X_CT_d = (X_WPd @ CONFIG.X_PC_transform()).inverse() @ CONFIG.X_WT_transform()
    np.testing.assert_allclose(
        CONFIG.X_CdT_transform().GetAsMatrix34(), X_CT_d.GetAsMatrix34(), atol=1e-4
    )


def test_tag_visibility_along_an_interpolated_platform_path():
    """A straight line + slerp from X_WP0 to X_WP* is not the servo path: it
    swings the tag towards the bottom edge. With the defaults the tag stays
    in view over the first 55 % and the last 20 % of that path, and its
    centre stays inside the image all the way."""
    rotations = Rotation.from_matrix([X.rotation().matrix() for X in (X_WP0, X_WPd)])
    slerp = Slerp([0.0, 1.0], rotations)
    k = CONFIG.intrinsics
    for t in np.linspace(0.0, 1.0, 41):
        X_WP = RigidTransform(
            RotationMatrix(slerp(t).as_matrix()),
            (1 - t) * X_WP0.translation() + t * X_WPd.translation(),
        )
        X_CT = (X_WP @ CONFIG.X_PC_transform()).inverse() @ CONFIG.X_WT_transform()
        in_view = tag_in_view(X_CT, CONFIG.K(), k.width, k.height, CONFIG.tag_size_m)
        if t <= 0.55 or t >= 0.8:
            assert in_view, t
        p = X_CT.translation()
        uv = p[:2] / p[2] * [k.fx, k.fy] + [k.cx, k.cy]
        assert 0 < uv[0] < k.width and 0 < uv[1] < k.height, t


def test_main_prints_the_residuals(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "X_PC" in out and "mm" in out and "deg" in out
