"""analysis.metrics: the offline Π of eq. 10 in its two variants, on a real
short run and on logs older than the logged depth and θu."""

import numpy as np
import pytest

from analysis.metrics import measured_depth_theta_u, stability_offline
from cdpr_drake.model.control import rotation_from_theta_u
from cdpr_drake.model.features import features_from_pose
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.simulation.metrics import stability_from_logs


def test_monitor_variant_is_the_library_criterion(short_e4_run):
    meta, s = short_e4_run.meta, short_e4_run.signals
    min_eig, n_taut = stability_offline(meta, s)
    ref_eig, ref_taut = stability_from_logs(meta, s)
    np.testing.assert_array_equal(min_eig, ref_eig)
    np.testing.assert_array_equal(n_taut, ref_taut)
    paper, _ = stability_offline(meta, s, variant="paper")
    assert paper.shape == min_eig.shape and np.all(np.isfinite(paper))
    with pytest.raises(ValueError, match="variant"):
        stability_offline(meta, s, variant="online")


def test_logs_without_depth_and_theta_u(short_e4_run):
    """Older logs hold only s: the depth and θu recovered from it give the
    same criterion, sample by sample, up to the recovery's round-off."""
    meta, s = short_e4_run.meta, short_e4_run.signals
    k = slice(0, len(s["t"]), 5)  # every fifth sample: the recovery is slow
    logged = {key: v[k] for key, v in s.items() if np.ndim(v) and len(v) == len(s["t"])}
    old = {key: v for key, v in logged.items() if key not in ("depth", "theta_u_CdC")}
    min_eig, n_taut = stability_offline(meta, old)
    ref_eig, ref_taut = stability_from_logs(meta, logged)
    np.testing.assert_array_equal(n_taut, ref_taut)
    np.testing.assert_allclose(min_eig, ref_eig, rtol=0, atol=1e-6)


def test_depth_and_theta_u_from_the_feature_vector(e4_scenario):
    X_CdT = e4_scenario.camera.X_CdT_transform()
    X_CT = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [165.0, 10.0, 179.0])
    s, Z, tu = features_from_pose(X_CT, X_CdT)
    near = pose_from_xyz_rxyz_deg([0.1, -0.05, 0.26], [166.0, 9.0, 178.0])
    _, _, tu_near = features_from_pose(near, X_CdT)
    Z_hat, tu_hat = measured_depth_theta_u(s, X_CdT, rotation_from_theta_u(tu_near))
    assert Z_hat == pytest.approx(Z, abs=1e-12)
    np.testing.assert_allclose(tu_hat, tu, atol=1e-9)
