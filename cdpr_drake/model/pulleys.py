"""Swivel pulleys: where a cable leaves its exit pulley, and how long the
path from the pulley to the platform is.

The pulley kinematics of Pott (Cable-Driven Parallel Robots: Theory and
Application, Springer 2018), as WireX and cdpyr implement them; CASPR's
`base_rotating_pulley` (fixed_location, cable_entry_vector, pulley_radius)
is the same pulley. A pulley of radius r swivels about the axis e (a unit
vector, the way the cable travels as it enters the pulley) through the point
F where the cable enters it, tangentially, along e. It turns to the plane
that holds e and the platform's anchor point B, so its centre is

    M = F + r u,   u = the unit part of B − F normal to e.

The cable wraps the pulley by β from F and leaves it tangentially at C,
straight towards B. With (b_u, b_e) the components of B − M along u and e
and d = |B − M| > r,

    β = π − arccos(r / d) − atan2(b_e, b_u),
    C = M + r (−cos β u + sin β e),

(computed without trigonometry as C − M = ρ [ρ (b_u, b_e) + √(1 − ρ²)
(−b_e, b_u)], ρ = r/d, and β = π − atan2 of C − M, taken in
(−π/2, 3π/2]),

and the path the winch pays out from F is r β + |B − C|, |B − C| =
√(d² − r²). Moving B changes that path by u_CB · δB to first order (the
arc and the free span trade length at the tangent point), so a straight
cable pulls B along C − B with the path's stretch, as a point pulley at C
would.

r = 0 is the point pulley at F, exactly: C = F and β does not count.

β is the wrap from the entry: near π/2 for an anchor level with the pulley,
near π for one far below a pulley entered upwards (a cable that comes up a
pillar and goes over the top). The formula gives β < 0, a pulley that would
have to swivel through its axis, only for an anchor ahead of the pulley
along e and closer to the swivel axis than r, which the platform of a robot
whose cables enter their pulleys from outside the workspace does not reach.
"""

import math

import numpy as np

# β above this is the branch of β < 0, taken there (3π/2).
WRAP_LIMIT = 1.5 * math.pi


def normal_to(e) -> tuple[float, float, float]:
    """A unit vector normal to the unit vector e (deterministic): e × the
    world axis least aligned with e, normalised."""
    ex, ey, ez = e
    ax, ay, az = abs(ex), abs(ey), abs(ez)
    if ax <= ay and ax <= az:  # e × x̂
        nx, ny, nz = 0.0, ez, -ey
    elif ay <= az:  # e × ŷ
        nx, ny, nz = -ez, 0.0, ex
    else:  # e × ẑ
        nx, ny, nz = ey, -ex, 0.0
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / n, ny / n, nz / n


def pulley_exit(F, e, r: float, B) -> tuple[float, float, float, float]:
    """Where the cable leaves a swivel pulley for anchor point B (all in W):
    (cx, cy, cz, β), C the exit point and β the wrap angle (rad). F is where
    the cable enters, e the unit swivel axis (the way the cable travels as
    it enters), r ≥ 0 the radius. Plain floats (the plant's reference, which
    cable_core.c repeats formula for formula).

    r = 0 gives C = F and β = 0. An anchor on the swivel axis turns the
    pulley towards normal_to(e); one inside the pulley's circle (d ≤ r, not
    a state a cable reaches) leaves at the tangent of d = r."""
    fx, fy, fz = F
    ex, ey, ez = e
    if r == 0.0:
        return fx, fy, fz, 0.0
    gx, gy, gz = B[0] - fx, B[1] - fy, B[2] - fz
    ge = gx * ex + gy * ey + gz * ez
    # The part of F → B normal to the axis points the pulley's centre.
    nx, ny, nz = gx - ge * ex, gy - ge * ey, gz - ge * ez
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    if n > 0.0:
        ux, uy, uz = nx / n, ny / n, nz / n
    else:
        ux, uy, uz = normal_to(e)
        n = 0.0
    b_u = n - r  # B − M along u and e, M = F + r u
    b_e = ge
    d = math.sqrt(b_u * b_u + b_e * b_e)
    rho = r / d if d > r else 1.0
    # The tangent point: B − M turned by acos ρ and scaled by ρ (no
    # trigonometry but the wrap's one atan2).
    s = math.sqrt(1.0 - rho * rho)
    c_u = rho * (rho * b_u - s * b_e)  # C − M along u and e
    c_e = rho * (rho * b_e + s * b_u)
    beta = math.pi - math.atan2(c_e, c_u)
    if beta > WRAP_LIMIT:  # the branch of β < 0 (the module's docstring)
        beta -= 2.0 * math.pi
    cu = c_u + r  # C − F along u
    return (
        fx + cu * ux + c_e * ex,
        fy + cu * uy + c_e * ey,
        fz + cu * uz + c_e * ez,
        beta,
    )


def pulley_path(F, e, r: float, B) -> tuple[np.ndarray, float, float]:
    """(p_WC, β, path): the exit point, the wrap angle and the length of
    the cable's path from F over the pulley to B, r β + |B − C| (numpy in,
    numpy out, for tests and reports)."""
    cx, cy, cz, beta = pulley_exit(
        tuple(map(float, F)), tuple(map(float, e)), float(r), tuple(map(float, B))
    )
    C = np.array([cx, cy, cz])
    return C, beta, float(r) * beta + float(np.linalg.norm(np.asarray(B) - C))
