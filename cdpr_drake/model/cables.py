"""The cables of a robot as built, at rest: where they leave their pulleys,
the forces they pull the platform with, and the lengths a winch pays out
for given tensions (the statics of systems/plant.py's robot-as-built law,
without damping).

A length here is what a drum has paid out from the pulley's entry point F_i
(the plant's l_true = drum_scale · l + length_offset for a winch's count l).
Tensions are at the platform's end B_i unless said otherwise.
"""

import math

import numpy as np
from pydrake.math import RigidTransform

from cdpr_drake.model.catenary import solve_span
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.pulleys import pulley_exit
from cdpr_drake.model.robot import Robot


def anchor_points_W(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """B_i in W (m × 3)."""
    return X_WP.translation() + robot.p_PB @ X_WP.rotation().matrix().T


def exit_points(robot: Robot, X_WP: RigidTransform):
    """(p_WC (m × 3), β (m,)): where each cable leaves its pulley at X_WP
    and its wrap angle (F_i and β = 0 for a point pulley)."""
    p_WB = anchor_points_W(robot, X_WP)
    out = [
        pulley_exit(tuple(F), tuple(e), float(r), tuple(B))
        for F, e, r, B in zip(
            robot.p_WF.tolist(),
            robot.pulley_axis_W.tolist(),
            robot.pulley_radius.tolist(),
            p_WB.tolist(),
            strict=True,
        )
    ]
    out = np.array(out).reshape(-1, 4)
    return out[:, :3], out[:, 3]


def weight_per_length(robot: Robot, gravity_W=GRAVITY_W) -> np.ndarray:
    """w_i = μ_i g (N/m), g = −gravity_W's z."""
    return robot.cable_mass_per_length * float(-np.asarray(gravity_W)[2])


def end_forces(robot: Robot, X_WP: RigidTransform, lengths, gravity_W=GRAVITY_W):
    """At rest at X_WP with the drums' lengths `lengths` (l_true): (f_B (m ×
    3), the force each cable pulls B_i with in W; τ_B (m,); τ_C (m,), at
    the pulley's exit, the winch's end). A straight cable pulls only while
    its path r β + d exceeds its length."""
    p_WB = anchor_points_W(robot, X_WP)
    p_WC, beta = exit_points(robot, X_WP)
    w = weight_per_length(robot, gravity_W)
    m = robot.num_cables
    f, tau_B, tau_C = np.zeros((m, 3)), np.zeros(m), np.zeros(m)
    for i in range(m):
        g = p_WB[i] - p_WC[i]
        d = float(np.linalg.norm(g))
        arc = float(robot.pulley_radius[i] * beta[i])
        lt = float(lengths[i])
        if w[i] == 0.0:
            tau = robot.EA[i] / lt * (arc + d - lt) if arc + d > lt else 0.0
            f[i] = -tau * g / d
            tau_B[i] = tau_C[i] = tau
            continue
        h = math.hypot(g[0], g[1])
        span = solve_span(h, float(g[2]), lt, float(robot.EA[i]), float(w[i]), arc)
        V_B = span.V_B(float(w[i]))
        if h > 0:
            f[i, :2] = -span.H * g[:2] / h
        f[i, 2] = -V_B
        tau_B[i], tau_C[i] = span.tension_B(float(w[i])), span.tension_C()
    return f, tau_B, tau_C


def net_wrench(
    robot: Robot, X_WP: RigidTransform, lengths, gravity_W=GRAVITY_W
) -> np.ndarray:
    """[torque about the CoM; force] (W) of the cables and gravity at rest at
    X_WP: zero where the platform hangs in balance."""
    f, _, _ = end_forces(robot, X_WP, lengths, gravity_W)
    R = X_WP.rotation().matrix()
    p_WB = anchor_points_W(robot, X_WP)
    p_Wcm = X_WP.translation() + R @ robot.p_PScm
    weight = robot.mass * np.asarray(gravity_W, dtype=float)
    torque = np.sum(np.cross(p_WB - p_Wcm, f), axis=0)
    return np.concatenate([torque, f.sum(axis=0) + weight])


def lengths_for_tensions(
    robot: Robot, X_WP: RigidTransform, tensions, gravity_W=GRAVITY_W
) -> np.ndarray:
    """The drums' lengths (l_true) that give the tensions τ_B at rest at
    X_WP: EA D / (EA + τ) for a straight cable (D = r β + d), and for a
    heavy one the root of τ_B(l) = τ (τ_B falls as l grows) by a bracketed
    secant."""
    p_WB = anchor_points_W(robot, X_WP)
    p_WC, beta = exit_points(robot, X_WP)
    w = weight_per_length(robot, gravity_W)
    out = np.zeros(robot.num_cables)
    for i, tau in enumerate(np.asarray(tensions, dtype=float)):
        g = p_WB[i] - p_WC[i]
        d = float(np.linalg.norm(g))
        arc = float(robot.pulley_radius[i] * beta[i])
        EA = float(robot.EA[i])
        straight = EA * (arc + d) / (EA + tau)
        if w[i] == 0.0:
            out[i] = straight
            continue
        h, v = math.hypot(g[0], g[1]), float(g[2])

        def excess(lt, i=i, h=h, v=v, arc=arc, EA=EA, tau=tau):
            return (
                solve_span(h, v, lt, EA, float(w[i]), arc).tension_B(float(w[i])) - tau
            )

        out[i] = _falling_root(excess, straight, 1e-3 * straight, 1e-12 * (1 + d))
    return out


def _falling_root(f, x, step, tol) -> float:
    """A root of the decreasing function f near x: a bracket by doubling
    steps, then the secant method, bisecting when it leaves the bracket."""
    fx = f(x)
    lo, hi, f_lo, f_hi = x, x, fx, fx
    k = 0
    while f_lo < 0.0 and k < 60:  # f(lo) must be ≥ 0: shorter
        hi, f_hi = lo, f_lo
        lo = lo - step * 2.0**k
        f_lo = f(lo)
        k += 1
    while f_hi > 0.0 and k < 120:
        lo, f_lo = hi, f_hi
        hi = hi + step * 2.0**k
        f_hi = f(hi)
        k += 1
    for _ in range(200):
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        fx = f(x)
        if fx >= 0.0:
            lo, f_lo = x, fx
        else:
            hi, f_hi = x, fx
        if hi - lo <= tol:
            break
    return 0.5 * (lo + hi)


def homing_offsets(
    robot: Robot, X_WP: RigidTransform, tensions, counts, gravity_W=GRAVITY_W
) -> np.ndarray:
    """The drum offsets that home a robot as built at X_WP: with the winches
    counting `counts` (what the paper's model computes for `tensions`), the
    drums have paid out lengths_for_tensions, so that the platform starts
    there holding those tensions. offset = l_true − drum_scale · count."""
    l_true = lengths_for_tensions(robot, X_WP, tensions, gravity_W)
    return l_true - robot.drum_scale * np.asarray(counts, dtype=float)


def homed(
    robot: Robot, X_WP: RigidTransform, tensions, counts, zero_errors=0.0
) -> Robot:
    """`robot` with the length_offset_m that homes it at X_WP
    (homing_offsets) plus the drums' zero errors: what a plant needs to
    start a robot as built at the lengths the paper's model counts."""
    offsets = homing_offsets(robot, X_WP, tensions, counts) + zero_errors
    return robot.with_changes(length_offset_m=np.asarray(offsets).tolist())
