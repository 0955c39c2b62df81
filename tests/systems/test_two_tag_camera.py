"""TwoTagCamera's frame in one scalar pass gives model.camera's tag_in_view
and project_tag_corners (plus the seeded noise) bit for bit, margin
included, on poses in and out of view."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from cdpr_drake.model.camera import CameraConfig, project_tag_corners, tag_in_view
from cdpr_drake.systems.tracking import TwoTagCamera

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("sigma, margin", [(0.0, 0.0), (0.5, 10.0)])
def test_the_frame_is_the_numpy_forms_bit_for_bit(sigma, margin):
    config = dataclasses.replace(CameraConfig(), pixel_noise_std_px=sigma, seed=3)
    camera = TwoTagCamera(config, None)
    K, k = config.K(), config.intrinsics
    X_CT0 = config.X_CdT_transform()
    seen = 0
    for i in range(300):
        dX = RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.3, 3)), RNG.normal(0.0, 0.1, 3)
        )
        X_CT = X_CT0 @ dX
        uv = camera._frame(X_CT, margin, 7, 1)
        if not tag_in_view(X_CT, K, k.width, k.height, config.tag_size_m, margin):
            assert uv is None, i
            continue
        seen += 1
        want, _ = project_tag_corners(X_CT, K, config.tag_size_m)
        if sigma > 0:
            rng = np.random.default_rng([3, 7, 1])
            want = want + rng.normal(0.0, sigma, want.shape)
        np.testing.assert_array_equal(uv, want.reshape(-1))
    assert 30 < seen < 300
