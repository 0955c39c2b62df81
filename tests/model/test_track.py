"""Track.point: linear between the track's points, as np.interp is."""

import dataclasses

import numpy as np
import pytest

from cdpr_drake.model.tracking import Track, load_tracking_scenario


@pytest.mark.parametrize("shape", ["ellipse", "rounded_rectangle"])
def test_point_is_np_interp_between_the_tracks_points(shape):
    config = dataclasses.replace(load_tracking_scenario("tracking").track, shape=shape)
    track = Track(config)
    phases = np.concatenate(
        [np.random.default_rng(4).uniform(-3.0, 3.0, 2000), [0.0, 0.5, 1.0, -1.0]]
    )
    for phase in phases:
        s = (phase % 1.0) * track.perimeter
        want = [np.interp(s, track._s, track._xy[:, k]) for k in (0, 1)]
        got = track.point(phase)
        np.testing.assert_allclose(got[:2], want, rtol=0, atol=1e-15)
        assert got[2] == config.height_m
    # A whole lap brings the tag back to where it started.
    np.testing.assert_allclose(track.point(0.25), track.point(1.25), atol=1e-15)
