"""Swivel pulleys (model/pulleys.py) against computations of their own: the
exit point found numerically as the tangent point on the pulley's circle in
the plane that holds the swivel axis and the anchor, CASPR's closed form of
its base_rotating_pulley, a finite difference of the path, and the point
pulley at r = 0, exactly."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cdpr_drake.model.pulleys import normal_to, pulley_exit, pulley_path


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _cases(n=40, seed=3):
    """Pulleys at a frame's top corner entered upwards, sideways or at a
    slant, and anchors below and beside them, as on a suspended robot."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        F = rng.uniform(-1, 1, 3) + [0, 0, 2]
        e = _unit(rng.normal(size=3) + [0, 0, 1.5 * rng.choice([1, -1])])
        r = rng.uniform(0.005, 0.1)
        B = F + rng.uniform(-2, 2, 3) - [0, 0, rng.uniform(0.3, 2)]
        # The anchor away from the swivel axis (the formula's domain).
        g = B - F
        if np.linalg.norm(g - (g @ e) * e) < 3 * r:
            continue
        yield F, e, r, B


def _tangent_point(F, e, r, B):
    """The exit point and wrap angle found numerically: the swivel angle φ
    whose plane (e, u(φ)) holds B on the u side, by a root of the plane's
    normal against B − F; then the point P(θ) = M + r (−cos θ u + sin θ e)
    where the cable leaves towards B along its direction of travel, by a
    root of (B − P)·(P − M) with (B − P) along P's tangent."""
    u1 = np.array(normal_to(e))
    u2 = np.cross(e, u1)

    def u(phi):
        return math.cos(phi) * u1 + math.sin(phi) * u2

    def off_plane(phi):
        return (B - F) @ np.cross(e, u(phi))

    grid = np.linspace(0, 2 * math.pi, 73)
    roots = [
        brentq(off_plane, a, b, xtol=1e-15)
        for a, b in zip(grid[:-1], grid[1:], strict=True)
        if off_plane(a) * off_plane(b) < 0
    ]
    phi = next(p for p in roots if (B - F) @ u(p) > 0)
    uu = u(phi)
    M = F + r * uu

    def P(theta):
        return M + r * (-math.cos(theta) * uu + math.sin(theta) * e)

    def tangency(theta):
        return (B - P(theta)) @ (P(theta) - M)

    def travel(theta):  # the direction of travel on the circle at θ
        return math.sin(theta) * uu + math.cos(theta) * e

    grid = np.linspace(0, 2 * math.pi, 721)
    for a, b in zip(grid[:-1], grid[1:], strict=True):
        if tangency(a) * tangency(b) < 0:
            theta = brentq(tangency, a, b, xtol=1e-15)
            if travel(theta) @ (B - P(theta)) > 0:
                return P(theta), theta
    raise AssertionError("no tangent point")


def test_exit_point_and_length_match_the_numerical_tangent_point():
    count = 0
    for F, e, r, B in _cases():
        C, beta, path = pulley_path(F, e, r, B)
        C_ref, beta_ref = _tangent_point(F, e, r, B)
        np.testing.assert_allclose(C, C_ref, atol=1e-12)
        assert beta == pytest.approx(beta_ref, abs=1e-10)
        assert path == pytest.approx(
            r * beta_ref + np.linalg.norm(B - C_ref), abs=1e-12
        )
        # The cable leaves tangentially: B − C ⊥ C − M, |C − M| = r.
        count += 1
    assert count > 20


def caspr_leaving_location(r_F, v_F, r_B, R):
    """CASPR's BaseRotatingPulleyAttachment.ComputePulleyLeavingLocation,
    written out from its equations: the centre from the plane of v_F and
    F → B, the exit point by the tangent's ρ = R / |B − centre|, the arc
    R acos(n1 · n2) (valid for wraps up to π)."""
    v_FB = r_B - r_F
    n_plane = np.cross(v_F, v_FB)
    n_unit = n_plane / np.linalg.norm(n_plane)
    v_FC = np.cross(n_plane, v_F)
    r_C = r_F + R * v_FC / np.linalg.norm(v_FC)
    rho = R / np.linalg.norm(r_B - r_C)
    r_A = (
        r_C
        + rho**2 * (r_B - r_C)
        - rho * math.sqrt(1 - rho**2) * np.cross(n_unit, r_B - r_C)
    )
    n1 = _unit(r_F - r_C)
    n2 = _unit(r_A - r_C)
    return r_A, R * math.acos(np.clip(n1 @ n2, -1, 1))


def test_caspr_closed_form_agrees_where_the_wrap_is_below_pi():
    checked = 0
    for F, e, r, B in _cases(seed=5):
        C, beta, _ = pulley_path(F, e, r, B)
        if not 0.05 < beta < math.pi - 0.05:
            continue
        A_caspr, arc_caspr = caspr_leaving_location(F, e, B, r)
        np.testing.assert_allclose(C, A_caspr, atol=1e-12)
        assert r * beta == pytest.approx(arc_caspr, abs=1e-9)
        checked += 1
    assert checked > 10


def test_the_path_changes_along_the_free_span_to_first_order():
    """d(r β + |B − C|)/dB = (B − C)/|B − C|: the arc and the span trade
    length at the tangent point, so the cable pulls B along C − B."""
    for F, e, r, B in list(_cases(seed=7))[:10]:
        C, _, _ = pulley_path(F, e, r, B)
        u = _unit(B - C)
        h = 1e-6
        gradient = [
            (pulley_path(F, e, r, B + h * k)[2] - pulley_path(F, e, r, B - h * k)[2])
            / (2 * h)
            for k in np.eye(3)
        ]
        np.testing.assert_allclose(gradient, u, atol=1e-8)


def test_zero_radius_is_the_point_pulley_exactly():
    F, e, B = (0.4, -0.5, 1.2), (0.0, 0.0, 1.0), (0.1, 0.2, 0.3)
    assert pulley_exit(F, e, 0.0, B) == (*F, 0.0)
    C, beta, path = pulley_path(F, e, 0.0, B)
    assert path == float(np.linalg.norm(np.subtract(B, F)))
    # Small radii approach it continuously: the exit point within ~r.
    for r in (1e-3, 1e-6, 1e-9):
        C, _, path_r = pulley_path(F, e, r, B)
        assert np.linalg.norm(C - F) < 2 * r
        assert abs(path_r - path) < 4 * r


def test_wrap_angles_of_a_pulley_entered_upwards():
    """Entered upwards (e = +z), the cable wraps a quarter turn to an anchor
    level with the pulley and nearly half a turn to one far below it."""
    F, e, r = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02
    _, beta_level = pulley_path(F, e, r, (5.0, 0.0, 0.0))[:2]
    assert beta_level == pytest.approx(math.pi - math.acos(r / (5.0 - r)), abs=1e-12)
    _, beta_below = pulley_path(F, e, r, (r, 0.0, -100.0))[:2]
    assert beta_below == pytest.approx(math.pi, abs=1e-3)


def test_an_anchor_on_the_swivel_axis_turns_the_pulley_towards_a_fixed_side():
    F, e, r = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02
    C, beta, _ = pulley_path(F, e, r, (0.0, 0.0, -1.0))
    assert np.all(np.isfinite(C)) and math.isfinite(beta)
    n = np.array(normal_to(e))
    assert abs(n @ e) < 1e-15 and np.linalg.norm(n) == pytest.approx(1.0)
    # The pulley's centre lies on that side.
    assert (C - np.asarray(F)) @ n > 0
