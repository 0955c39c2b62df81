"""The elastic catenary (model/catenary.py) against references of its own:
Irvine's closed form evaluated forward in 40-digit decimal arithmetic, a
lumped-mass chain solved statically with scipy (agreement improving with the
number of masses) for a 15 m cable, the straight elastic cable (w → 0), the
inextensible catenary's cosh (EA → ∞), a vertical cable in closed form and a
slack cable that still pulls with its weight."""

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from scipy.optimize import minimize

from cdpr_drake.model.catenary import (
    Span,
    chord_stiffness,
    solve_span,
    span_end,
    span_energy,
    vertical_span,
)


def _dec_asinh(x: Decimal) -> Decimal:
    return (x + (x * x + 1).sqrt()).ln()


def irvine_end(H, V_C, L, EA, w):
    """Irvine's closed form as printed, x = HL/EA + (H/w)[asinh(V_B/H) −
    asinh(V_C/H)], z = (V_C L + wL²/2)/EA + (1/w)[T_B − T_C], in 40 digits,
    so that its own cancellation does not count."""
    getcontext().prec = 40
    H, V_C, L, w = (Decimal(float(v)) for v in (H, V_C, L, w))
    inv_EA = Decimal(0) if math.isinf(EA) else 1 / Decimal(float(EA))
    V_B = V_C + w * L
    T_C = (H * H + V_C * V_C).sqrt()
    T_B = (H * H + V_B * V_B).sqrt()
    x = H * L * inv_EA + (H / w) * (_dec_asinh(V_B / H) - _dec_asinh(V_C / H))
    z = (V_C * L + w * L * L / 2) * inv_EA + (T_B - T_C) / w
    return float(x), float(z)


def _spans(n, seed=11):
    """Spans of 1-15 m from taut to 40 % slack, light to heavy cables, some
    with a pulley's wrapped arc."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        h = rng.uniform(0.05, 12)
        v = rng.uniform(-10, 3)
        chord = math.hypot(h, v)
        l = chord * rng.uniform(0.995, 1.4)
        EA = 10 ** rng.uniform(3.5, 6.5)
        w = 10 ** rng.uniform(-2.5, 1)
        arc = rng.choice([0.0, rng.uniform(0.0, 0.15)])
        yield h, v, l, EA, w, arc


def test_solution_gives_back_the_end_point_by_irvines_closed_form():
    for h, v, l, EA, w, arc in _spans(300):
        span = solve_span(h, v, l, EA, w, arc)
        assert span.iterations >= 0
        x, z = irvine_end(span.H, span.V_C, span.L, EA, w)
        assert abs(x - h) < 1e-9 and abs(z - v) < 1e-9, (h, v, l, EA, w, arc)
        # The span is what the pulley's arc leaves of l, the arc stretched
        # under the tension at C.
        assert span.L == pytest.approx(l - arc / (1 + span.tension_C() / EA), abs=1e-12)


def test_warm_start_gives_the_same_span_in_as_few_iterations():
    for h, v, l, EA, w in [(6.0, -8.0, 10.02, 6e5, 0.4), (6.0, -8.0, 11.5, 6e5, 0.4)]:
        cold = solve_span(h, v, l, EA, w)
        assert solve_span(h, v, l, EA, w, guess=(cold.H, cold.V_C)).iterations == 0
        warm = solve_span(h + 1e-4, v, l, EA, w, guess=(cold.H, cold.V_C))
        again = solve_span(h + 1e-4, v, l, EA, w)
        assert warm.iterations <= min(again.iterations, 3)
        assert warm.H == pytest.approx(again.H, rel=1e-9)
        assert warm.V_C == pytest.approx(again.V_C, rel=1e-9)


def lumped_chain(h, v, L, EA, w, n):
    """A chain of n elastic links (unstretched L/n, stiffness EA n / L, no
    push) and n − 1 point masses of weight w L / n between C = (0, 0) and
    B = (h, v), in static balance: the minimum of its potential energy (the
    links' strain and the masses' weight, convex), found by scipy's
    trust-region Newton method and polished by Newton's steps. Returns the
    force it pulls B with, (f_x, f_z): the last link's tension along it, less
    half a link's weight lumped at B."""
    seg = L / n
    k = EA / seg

    def nodes(q):
        return np.vstack([[0.0, 0.0], q.reshape(-1, 2), [h, v]])

    def links(q):
        p = nodes(q)
        d = p[1:] - p[:-1]
        length = np.linalg.norm(d, axis=1)
        return p, d, length, np.maximum(length - seg, 0.0)

    def energy(q):
        p, _, _, stretch = links(q)
        return 0.5 * k * stretch @ stretch + w * seg * p[1:-1, 1].sum()

    def gradient(q):
        _, d, length, stretch = links(q)
        f = (k * stretch / length)[:, None] * d  # the pull along each link
        g = f[:-1] - f[1:]
        g[:, 1] += w * seg
        return g.ravel()

    def hessian(q):
        _, d, length, stretch = links(q)
        Hm = np.zeros((2 * (n - 1), 2 * (n - 1)))
        for j in range(n):  # link j joins nodes j and j + 1
            if stretch[j] <= 0.0:
                continue
            u = d[j] / length[j]
            K = k * (
                (1 - seg / length[j]) * np.eye(2) + seg / length[j] * np.outer(u, u)
            )
            for a in (j - 1, j):  # interior node indices 0..n-2
                for b in (j - 1, j):
                    if 0 <= a < n - 1 and 0 <= b < n - 1:
                        sign = 1.0 if a == b else -1.0
                        Hm[2 * a : 2 * a + 2, 2 * b : 2 * b + 2] += sign * K
        return Hm

    # Start from the chord pushed down by a parabola as deep as the slack asks.
    s = np.linspace(0, 1, n + 1)[1:-1]
    sag = 0.3 * math.sqrt(max(L * L - h * h - v * v, 1e-6 * L * L))
    q0 = np.column_stack([s * h, s * v - 4 * sag * s * (1 - s)]).ravel()
    sol = minimize(
        energy,
        q0,
        jac=gradient,
        hess=hessian,
        method="trust-exact",
        options={"gtol": 1e-11 * w * L, "maxiter": 2000},
    )
    q = sol.x
    for _ in range(5):  # Newton's steps on the balance, to rounding
        q = q - np.linalg.solve(hessian(q), gradient(q))
    assert np.max(np.abs(gradient(q))) < 1e-9 * w * L
    sol.x = q
    _, d, length, stretch = links(sol.x)
    f_last = k * stretch[-1] / length[-1] * d[-1]  # the last link pulls B back
    return -f_last + [0.0, -0.5 * w * seg]


@pytest.mark.parametrize(
    "h, v, L, EA, w",
    [
        (10.0, -11.0, 15.0, 2e4, 0.4),  # a 15 m cable, a third slack
        (12.0, -8.9, 15.0, 6e5, 0.4),  # a 15 m cable, nearly taut
    ],
)
def test_a_15_m_cable_agrees_with_a_lumped_mass_chain_better_as_it_grows(
    h, v, L, EA, w
):
    span = solve_span(h, v, L, EA, w)
    f_B = np.array([-span.H, -span.V_B(w)])
    errors = []
    for n in (8, 16, 32):
        errors.append(np.linalg.norm(lumped_chain(h, v, L, EA, w, n) - f_B))
    assert errors[0] > errors[1] > errors[2]
    # Second order in the link length: each halving divides the error by ~4.
    assert errors[1] / errors[2] > 3.0
    assert errors[2] < 1e-3 * np.linalg.norm(f_B)


def test_a_light_cable_is_the_straight_elastic_cable():
    """w → 0: the tension at both ends goes to EA (d − L)/L along the chord,
    the difference shrinking with w."""
    h, v, L, EA = 3.0, -4.0, 4.99, 5000.0
    straight = EA * (5.0 - L) / L
    previous = None
    for w in (1e-2, 1e-4, 1e-6, 1e-9):
        span = solve_span(h, v, L, EA, w)
        difference = abs(span.tension_B(w) - straight)
        assert difference < w * L
        direction = np.array([-span.H, -span.V_B(w)]) / span.tension_B(w)
        np.testing.assert_allclose(direction, [-0.6, 0.8], atol=w * L / straight)
        if previous is not None:
            assert difference < previous
        previous = difference


def test_an_inextensible_cable_hangs_as_the_cosh_catenary():
    """EA = ∞: z = a cosh((x − x0)/a) + c with a = H/w, and the arc length
    between the ends, a [sinh((h − x0)/a) − sinh(−x0/a)], is the cable's L."""
    for h, v, L, w in [
        (8.0, -3.0, 9.5, 0.3),
        (5.0, 2.0, 7.0, 1.0),
        (1.0, -6.0, 8.0, 2.0),
    ]:
        span = solve_span(h, v, L, math.inf, w)
        assert span.iterations >= 0
        a = span.H / w
        x0 = -a * math.asinh(span.V_C / span.H)  # dz/dx = V/H at C
        assert a * (math.cosh((h - x0) / a) - math.cosh(-x0 / a)) == pytest.approx(
            v, abs=1e-9
        )
        arc = a * (math.sinh((h - x0) / a) - math.sinh(-x0 / a))
        assert arc == pytest.approx(L, abs=1e-9)
        # A very stiff cable approaches it.
        stiff = solve_span(h, v, L, 1e12, w)
        assert stiff.H == pytest.approx(span.H, rel=1e-6)


def test_a_vertical_cable_in_closed_form():
    """h = 0 and taut: a heavy elastic cable hanging |v| below C carries
    T_B = EA (|v| − L)/L − w L/2 at its lower end, T_B + w L at the top."""
    v, L, EA, w = -5.0, 4.99, 5000.0, 1.0
    span = vertical_span(v, L, EA, w)
    T_B = EA * (abs(v) - L) / L - w * L / 2
    assert -span.V_B(w) == pytest.approx(T_B, rel=1e-12)
    assert -span.V_C == pytest.approx(T_B + w * L, rel=1e-12)
    assert span.H == 0.0
    # A nearly vertical span solved by Newton's method agrees.
    near = solve_span(1e-7, v, L, EA, w)
    assert near.tension_B(w) == pytest.approx(T_B, rel=1e-9)
    # Slack and folded (the lowest point between the ends): from
    # (V_C L + w L²/2)/EA + (2 V_C + w L)/w = v.
    v, L = -3.0, 5.0
    folded = vertical_span(v, L, EA, w)
    V_C = (v - w * L * L / (2 * EA) - L) / (L / EA + 2 / w)
    assert folded.V_C == pytest.approx(V_C, rel=1e-12)
    assert folded.V_C < 0 < folded.V_B(w)


def test_a_slack_heavy_cable_still_pulls_with_its_weight():
    """A chord shorter than the cable: it hangs below the chord and pulls B
    with part of its weight, less as it gets slacker but never zero."""
    h, v, EA, w = 4.0, -3.0, 5e4, 0.5
    lengths = [5.0 * f for f in (1.0, 1.05, 1.2, 1.5)]
    tensions = [solve_span(h, v, L, EA, w).tension_B(w) for L in lengths]
    assert all(t > 0 for t in tensions)
    assert all(t < tensions[0] for t in tensions[1:])
    # Slack, it pulls with a part of its weight.
    assert all(t < w * L for t, L in zip(tensions[1:], lengths[1:], strict=True))


def test_span_end_is_irvines_form_without_its_cancellation():
    for h, v, l, EA, w, _ in _spans(50, seed=2):
        span = solve_span(h, v, l, EA, w)
        x, z = span_end(span.H, span.V_C, span.L, EA, w)
        x_ref, z_ref = irvine_end(span.H, span.V_C, span.L, EA, w)
        assert x == pytest.approx(x_ref, abs=1e-12)
        assert z == pytest.approx(z_ref, abs=1e-12)


def test_the_end_force_is_minus_the_energy_gradient():
    """The span is conservative: moving B by δ changes its potential energy
    (strain and weight at fixed L) by −f_B · δ, f_B the force it pulls B with."""
    h, v, L, EA, w = 6.0, -7.0, 9.3, 2e4, 0.8
    span = solve_span(h, v, L, EA, w)
    f_B = np.array([-span.H, -span.V_B(w)])
    step = 1e-5
    gradient = []
    for dh, dv in ((step, 0.0), (0.0, step)):
        plus = span_energy(solve_span(h + dh, v + dv, L, EA, w), EA, w, 0.0)
        minus = span_energy(solve_span(h - dh, v - dv, L, EA, w), EA, w, 0.0)
        gradient.append((plus - minus) / (2 * step))
    np.testing.assert_allclose(gradient, -f_B, rtol=1e-6)


def test_span_is_a_plain_record():
    s = Span(2.0, -3.0, 4.0, 1)
    assert s.V_B(0.5) == -1.0
    assert s.tension_C() == pytest.approx(math.hypot(2.0, 3.0))


def _chord_pull(h, v, l, EA, w, arc):
    """The span's pull on B along its chord (N), B at (h, v) from C."""
    span = solve_span(h, v, l, EA, w, arc)
    chord = math.hypot(h, v)
    return (span.H * h + span.V_B(w) * v) / chord


@pytest.mark.parametrize(
    "h, v, l, EA, w, arc",
    [
        (3.0, -4.0, 4.999, 1e5, 0.05, 0.0),  # taut, light
        (3.0, -4.0, 4.999, 1e5, 20.0, 0.03),  # taut, heavy, on a pulley
        (12.0, -5.0, 13.05, 6e5, 2.5, 0.0),  # chord shorter: sagging
        (12.0, 2.0, 12.3, 6e5, 2.5, 0.1),  # B above C, sagging
        (0.0, -4.0, 3.999, 1e5, 5.0, 0.0),  # vertical, taut
        (0.0, -4.0, 4.2, 1e5, 5.0, 0.0),  # vertical, folded over
    ],
)
def test_chord_stiffness_is_the_pulls_finite_difference(h, v, l, EA, w, arc):
    """u·K u against a central difference of the solved span's pull along
    its chord as B moves along it."""
    span = solve_span(h, v, l, EA, w, arc)
    chord = math.hypot(h, v)
    ux, uz = h / chord, v / chord
    e = 1e-6 * chord
    # Moving B away from C stretches the span: its pull grows.
    plus = _chord_pull(h + e * ux, v + e * uz, l, EA, w, arc)
    minus = _chord_pull(h - e * ux, v - e * uz, l, EA, w, arc)
    k = chord_stiffness(span, h, v, l, EA, w, arc)
    assert k > 0
    assert k == pytest.approx((plus - minus) / (2 * e), rel=1e-5)


def test_chord_stiffness_of_a_light_cable_is_ea_over_l_and_less_as_it_sags():
    h, v, l, EA = 3.0, -4.0, 4.99, 1e5
    ratios = [
        chord_stiffness(solve_span(h, v, l, EA, w), h, v, l, EA, w) * l / EA
        for w in (1e-9, 1.0, 30.0, 300.0)
    ]
    assert ratios[0] == pytest.approx(1.0, abs=1e-9)
    assert ratios == sorted(ratios, reverse=True)
    assert ratios[-1] < 0.5
