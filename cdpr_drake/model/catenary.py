"""The elastic catenary: a heavy, elastic cable hanging between two points,
quasi-static (Irvine, Cable Structures, MIT Press 1981, ch. 2).

A span of unstretched length L, axial stiffness EA and weight w per unit of
unstretched length (N/m) runs from its upper end C (the pulley's exit) to
the platform's anchor point B, in the vertical plane through them. Let s be
the unstretched arc length from C, x the horizontal distance from C towards
B and z the height above C. The tension T(s) along the cable has a constant
horizontal part H ≥ 0 and a vertical part V(s) = V_C + w s, both of the
force that the cable beyond s pulls with, along +s. Irvine's closed form
gives the end point B = (x, z) at s = L:

    x = H L / EA + (H / w) [asinh(V_B / H) − asinh(V_C / H)],
    z = (V_C L + w L² / 2) / EA + (1 / w) [T_B − T_C],

with V_B = V_C + w L, T_C = √(H² + V_C²) and T_B = √(H² + V_B²). The cable
pulls C with (H, V_C) and B with −(H, V_B): for a cable hanging from C,
V_C < 0 and the platform is pulled up by −V_B.

Given the span (h, v) of B from C and L, `solve_span` finds (H, V_C) by
Newton's method on these two equations (in (ln H, V_C) for a cable heavier
than its tension, so that H stays positive however slack it is; a nested
pair of bracketed 1-D solves where Newton's steps stall), warm-started from
a previous solution and cold-started from Peyrot and Goulois's estimate
(J. Struct. Div. ASCE 105, 1979). The terms are evaluated in forms that
do not cancel as w → 0 (`span_end`), where the catenary becomes today's
straight elastic cable, and take EA = ∞ (the inextensible catenary).

The limits, which the tests check:
- w → 0: the straight elastic cable, T = EA (d − L) / L along the chord.
- EA → ∞: the inextensible catenary, z = a cosh((x − x0)/a) + c, a = H/w.
- a vertical span (h = 0): H = 0, `vertical_span` in closed form.
- a chord shorter than L: the cable still pulls, with its own weight (a
  slack heavy cable hangs below the chord); "slack" is then a tension at B
  below a threshold, never exactly zero.

A pulley wraps part of the cable: with `arc` the wrapped length (r β,
stretched, under the tension T_C of the cable's end at C, the pulley being
frictionless), the span's unstretched length is L = l − arc / (1 + T_C/EA)
for l the length paid out from the pulley's entry point, and the Newton
iteration carries that dependence.
"""

import dataclasses
import math

import numpy as np

# The residual, in metres, at which a span is solved (per metre of cable,
# plus a floor). Newton's fast path: its iterations and step halvings
# before the nested fallback takes over; the fallback's 1-D iterations.
TOLERANCE_PER_M = 1e-12
# Where no step lowers the residual any more (rounding, on a light cable a
# little slack, whose Jacobian is near singular), this many tolerances do.
STALL_FACTOR = 10.0
FAST_ITERATIONS = 30
FAST_HALVINGS = 12
MAX_ITERATIONS = 60
# Below this horizontal span (m) a cable is vertical (H = 0).
VERTICAL_SPAN_M = 1e-12


@dataclasses.dataclass(frozen=True)
class Span:
    """A solved span: H and V_C (N), L the unstretched span length (m, the
    part of the cable not wrapped on the pulley), and Newton's iterations
    (−1: it did not converge)."""

    H: float
    V_C: float
    L: float
    iterations: int

    def V_B(self, w: float) -> float:
        return self.V_C + w * self.L

    def tension_C(self) -> float:
        return _norm(self.H, self.V_C)

    def tension_B(self, w: float) -> float:
        return _norm(self.H, self.V_C + w * self.L)


def _norm(a: float, b: float) -> float:
    """√(a² + b²) as cable_core.c computes it (math.hypot rounds otherwise)."""
    return math.sqrt(a * a + b * b)


def _integrals(H, V_C, L, w):
    """G = ∫ds/T, Q = ∫H²/T³ ds, S = ∫V/T³ ds and P = ∫V/T ds over the span,
    in forms that do not cancel as w → 0. Returns (G, Q, S, P, V_B, T_C,
    T_B)."""
    V_B = V_C + w * L
    T_C = math.sqrt(H * H + V_C * V_C)
    T_B = math.sqrt(H * H + V_B * V_B)
    P = L * (V_C + V_B) / (T_C + T_B)
    S = P / (T_C * T_B)
    if V_C * V_B > 0.0:
        # asinh(V_B/H) − asinh(V_C/H) = asinh(w L k), without cancellation.
        k = (V_C + V_B) / (V_B * T_C + V_C * T_B)
        q = w * L * k
        G = L * k * (math.asinh(q) / q if q != 0.0 else 1.0)
        Q = H * H * L * k / (T_C * T_B)
    else:  # V changes sign along the span: the terms add, w > 0
        G = (math.asinh(V_B / H) - math.asinh(V_C / H)) / w
        Q = (V_B / T_B - V_C / T_C) / w
    return G, Q, S, P, V_B, T_C, T_B


def span_end(H: float, V_C: float, L: float, EA: float, w: float):
    """(x, z): where the span's far end is for end forces (H > 0, V_C),
    Irvine's closed form in the forms of _integrals. EA may be math.inf."""
    G, _, _, P, _, _, _ = _integrals(H, V_C, L, w)
    return H * L / EA + H * G, (V_C * L + 0.5 * w * L * L) / EA + P


def _span_length(l, arc, T_C, EA):
    """The unstretched span L = l − arc / (1 + T_C/EA), and dL/dT_C."""
    if arc == 0.0:
        return l, 0.0
    c = 1.0 / (1.0 + T_C / EA)
    return l - arc * c, arc * c * c / EA


def cold_guess(h: float, v: float, L: float, EA: float, w: float):
    """A first (H, V_C): along the chord with the straight cable's tension
    where the chord is longer than L, else Peyrot and Goulois's estimate of
    a sagging span."""
    chord = math.sqrt(h * h + v * v)
    if chord > L and math.isfinite(EA):
        T = EA * (chord - L) / L
        H = max(T * h / chord, 1e-9 * (T + w * L))
        return H, T * v / chord - 0.5 * w * L
    if L * L - v * v > h * h * (1.0 + 1e-12):
        lam = math.sqrt(3.0 * ((L * L - v * v) / (h * h) - 1.0))
    else:
        lam = 0.2
    lam = min(lam, 700.0)  # coth is 1 in double precision long before
    H = w * h / (2.0 * lam)
    return H, 0.5 * w * (v / math.tanh(lam) - L)


def solve_span(
    h: float,
    v: float,
    l: float,
    EA: float,
    w: float,
    arc: float = 0.0,
    guess=None,
) -> Span:
    """The end forces of a heavy elastic span whose far end is h > 0 m
    across and v m up from C, l m of cable paid out from the pulley's entry
    (arc m of it wrapped on the pulley, stretched), w > 0 N/m. Newton on
    Irvine's equations from `guess` (H, V_C) if it is usable, else from
    cold_guess; Span.iterations is −1 if it did not converge (the best
    iterate is returned). h ≤ VERTICAL_SPAN_M is vertical_span's case."""
    if h <= VERTICAL_SPAN_M:
        return vertical_span(v, l, EA, w, arc)
    tol = TOLERANCE_PER_M * (1.0 + l)
    if guess is not None and guess[0] > 0.0 and math.isfinite(guess[1]):
        H, V = float(guess[0]), float(guess[1])
    else:
        H, V = cold_guess(h, v, _span_length(l, arc, 0.0, EA)[0], EA, w)
    residual, J = _residual(H, V, h, v, l, EA, w, arc, want_jacobian=True)
    norm = _norm(*residual)
    for iteration in range(FAST_ITERATIONS + 1):
        if norm <= tol:
            return Span(H, V, _span_length(l, arc, _norm(H, V), EA)[0], iteration)
        if iteration == FAST_ITERATIONS:
            break
        # A cable lighter than its tension: in (H, V_C), where scaling the
        # end forces at a fixed angle (its stiff direction) is a straight
        # line. A heavier one: in (ln H, V_C) (J's first column times H),
        # so that H stays positive through decades of sag.
        linear = w * l < _norm(H, V)
        a, b, c, d = (
            (J[0], J[1], J[2], J[3]) if linear else (J[0] * H, J[1], J[2] * H, J[3])
        )
        det = a * d - b * c
        if det <= 0.0 or not math.isfinite(det):
            break
        d_H = -(d * residual[0] - b * residual[1]) / det
        d_V = -(a * residual[1] - c * residual[0]) / det
        if not linear:
            d_H = max(-8.0, min(8.0, d_H))
        t = 1.0
        for _ in range(FAST_HALVINGS):
            H_new = H + t * d_H if linear else H * math.exp(t * d_H)
            V_new = V + t * d_V
            if not H_new > 0.0:
                t *= 0.5
                continue
            r_new, J_new = _residual(H_new, V_new, h, v, l, EA, w, arc, True)
            n_new = _norm(*r_new)
            if n_new < norm or n_new <= tol:
                break
            t *= 0.5
        else:
            if norm <= STALL_FACTOR * tol:  # rounding stops an ill-conditioned span
                return Span(H, V, _span_length(l, arc, _norm(H, V), EA)[0], iteration)
            break
        H, V, residual, J, norm = H_new, V_new, r_new, J_new, n_new
    return _nested_solve(H, V, h, v, l, EA, w, arc, tol, FAST_ITERATIONS)


def _safeguarded_newton(f, t, step, tol):
    """A root of the increasing function f (t → (f, f')) near t: a bracket
    found by steps of `step` doubling outwards, then Newton's steps that
    bisect whenever they would leave it. Returns (t, iterations, ok)."""
    value, slope = f(t)
    lo = hi = t
    f_lo = f_hi = value
    n = 0
    while f_lo > 0.0 and n < 200:
        hi, f_hi, lo = lo, f_lo, lo - step * 2.0**n
        f_lo = f(lo)[0]
        n += 1
    while f_hi < 0.0 and n < 400:
        lo, f_lo, hi = hi, f_hi, hi + step * 2.0**n
        f_hi = f(hi)[0]
        n += 1
    if not f_lo <= 0.0 <= f_hi:
        return t, n, False
    if not lo <= t <= hi:
        t = 0.5 * (lo + hi)
        value, slope = f(t)
    for i in range(4 * MAX_ITERATIONS):
        if abs(value) <= tol:
            return t, n + i, True
        if value > 0.0:
            hi = t
        else:
            lo = t
        t_new = t - value / slope if slope > 0.0 else 0.5 * (lo + hi)
        t = t_new if lo < t_new < hi else 0.5 * (lo + hi)
        value, slope = f(t)
        if hi - lo <= 1e-15 * (abs(lo) + abs(hi)):
            return t, n + i, abs(value) <= tol
    return t, n + 4 * MAX_ITERATIONS, False


def _nested_solve(H, V, h, v, l, EA, w, arc, tol, spent):
    """The fallback of solve_span, slower and sure: for each H, z's
    equation alone for V_C (z rises with V_C), and x(H, V_C(H)) − h, which
    rises with H (J is positive definite, the Hessian of the span's
    complementary energy), for ln H; both by _safeguarded_newton."""
    iterations = spent
    state = {"V": V}

    def z_of_V(H_):
        def f(V_):
            r, J = _residual(H_, V_, h, v, l, EA, w, arc, True)
            return r[1], J[3]

        V_, n, ok = _safeguarded_newton(f, state["V"], 1.0 + abs(state["V"]), 0.1 * tol)
        state["V"] = V_
        return V_, n, ok

    def g(eta):
        nonlocal iterations
        H_ = math.exp(eta)
        V_, n, _ = z_of_V(H_)
        iterations += n
        r, J = _residual(H_, V_, h, v, l, EA, w, arc, True)
        dx_dH = J[0] - J[1] * J[2] / J[3]
        return r[0], H_ * dx_dH

    eta, n, ok = _safeguarded_newton(g, math.log(H), 1.0, tol)
    g(eta)  # V_C at the root's H: the bracket's search may have moved it
    H = math.exp(eta)
    V = state["V"]
    r, _ = _residual(H, V, h, v, l, EA, w, arc, False)
    ok = ok and _norm(*r) <= 10.0 * tol
    L = _span_length(l, arc, _norm(H, V), EA)[0]
    return Span(H, V, L, iterations + n if ok else -1)


def _residual(H, V, h, v, l, EA, w, arc, want_jacobian):
    """(x − h, z − v) at (H, V_C), and the Jacobian [∂x/∂H, ∂x/∂V_C,
    ∂z/∂H, ∂z/∂V_C] with the span's length following T_C (the pulley)."""
    T_C = math.sqrt(H * H + V * V)
    L, dL_dT = _span_length(l, arc, T_C, EA)
    G, Q, S, P, V_B, _, T_B = _integrals(H, V, L, w)
    x = H * L / EA + H * G
    z = (V * L + 0.5 * w * L * L) / EA + P
    residual = (x - h, z - v)
    if not want_jacobian:
        return residual, None
    j11 = L / EA + G - Q
    j12 = -H * S
    j22 = L / EA + Q
    if dL_dT != 0.0:
        x_L = H / EA + H / T_B
        z_L = V_B / EA + V_B / T_B
        L_H, L_V = dL_dT * H / T_C, dL_dT * V / T_C
        return residual, (
            j11 + x_L * L_H,
            j12 + x_L * L_V,
            j12 + z_L * L_H,
            j22 + z_L * L_V,
        )
    return residual, (j11, j12, j12, j22)


def _vertical_residual(V, v, l, EA, w, arc):
    """A vertical span's z − v at V_C, dz/dV_C and its unstretched length."""
    L, dL_dT = _span_length(l, arc, abs(V), EA)
    V_B = V + w * L
    if V >= 0.0:
        P, dP_dV, dP_dL = L, 0.0, 1.0
    elif V_B <= 0.0:
        P, dP_dV, dP_dL = -L, 0.0, -1.0
    else:
        P, dP_dV, dP_dL = (V + V_B) / w, 2.0 / w, 1.0
    z = (V * L + 0.5 * w * L * L) / EA + P
    dz_dL = V_B / EA + dP_dL
    dL_dV = dL_dT * (1.0 if V > 0.0 else -1.0)
    return z - v, L / EA + dP_dV + dz_dL * dL_dV, L


def chord_stiffness(
    span: Span, h: float, v: float, l: float, EA: float, w: float, arc: float = 0.0
) -> float:
    """u·K u (N/m): how fast the span's pull along its chord u = (h, v)/|(h, v)|
    grows as the far end moves along u, K = J⁻¹ the far end's stiffness at the
    solved span. A straight cable's EA/l as w → 0; less where the cable sags
    (what Ernst's equivalent modulus approximates for a shallow span, here
    exact). 0 where the Jacobian is singular."""
    if h <= VERTICAL_SPAN_M:
        slope = _vertical_residual(span.V_C, v, l, EA, w, arc)[1]
        return 1.0 / slope if slope > 0.0 else 0.0
    _, (a, b, c, d) = _residual(span.H, span.V_C, h, v, l, EA, w, arc, True)
    det = a * d - b * c
    if not (det > 0.0 and math.isfinite(det)):
        return 0.0
    chord = math.sqrt(h * h + v * v)
    ux, uz = h / chord, v / chord
    return (ux * ux * d - ux * uz * (b + c) + uz * uz * a) / det


def vertical_span(v: float, l: float, EA: float, w: float, arc: float = 0.0) -> Span:
    """A vertical span (H = 0), its far end v m above C (v < 0: below), by
    a safeguarded Newton on z(V_C), which rises monotonically: slope L/EA
    while the cable runs one way (taut), + 2/w where it folds over (a slack
    cable whose lowest point lies between its ends)."""
    tol = TOLERANCE_PER_M * (1.0 + l)

    def f(V):
        return _vertical_residual(V, v, l, EA, w, arc)

    # A bracket: z(V) − v changes sign between lo and hi.
    scale = w * l + (EA * abs(abs(v) - l) / l if math.isfinite(EA) else 1.0) + 1.0
    lo, hi = -scale, scale
    for _ in range(100):
        if not f(lo)[0] > 0.0:
            break
        lo *= 4.0
    for _ in range(100):
        if not f(hi)[0] < 0.0:
            break
        hi *= 4.0
    V = 0.5 * (lo + hi)
    for iteration in range(4 * MAX_ITERATIONS):
        r, slope, L = f(V)
        if abs(r) <= tol:
            return Span(0.0, V, L, iteration)
        if r > 0.0:
            hi = V
        else:
            lo = V
        step = V - r / slope if slope > 0.0 else 0.5 * (lo + hi)
        V = step if lo < step < hi else 0.5 * (lo + hi)
    return Span(0.0, V, f(V)[2], -1)


# --- energy, for the physics check -------------------------------------------

_GAUSS_S, _GAUSS_W = np.polynomial.legendre.leggauss(24)


def span_energy(span: Span, EA: float, w: float, z_C: float) -> float:
    """The span's potential energy (J): elastic, ∫ T² / (2 EA) ds, plus
    gravity, w ∫ (z_C + z(s)) ds, by 24-point Gauss–Legendre quadrature of
    the closed-form shape (exact to rounding for a smooth span)."""
    H, V_C, L = span.H, span.V_C, span.L
    V_B = V_C + w * L
    elastic = (H * H * L + L * (V_C * V_C + V_C * V_B + V_B * V_B) / 3.0) / (2.0 * EA)
    s = 0.5 * L * (_GAUSS_S + 1.0)
    V = V_C + w * s
    T_C = _norm(H, V_C)
    T = np.sqrt(H * H + V * V)
    z = (V_C * s + 0.5 * w * s * s) / EA + s * (V_C + V) / (T_C + T)
    gravity = w * (z_C * L + 0.5 * L * float(_GAUSS_W @ z))
    return elastic + gravity


def span_shape(span: Span, EA: float, w: float, n: int = 50) -> np.ndarray:
    """n points (x, z) along the span from C, for drawings and tests."""
    s = np.linspace(0.0, span.L, n)
    H, V_C = span.H, span.V_C
    out = [span_end(H, V_C, si, EA, w) if si > 0 else (0.0, 0.0) for si in s]
    return np.array(out)
