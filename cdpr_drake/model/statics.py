"""Holding the platform at rest on any number of cables: where it can be held
near a requested pose, with which tensions and unstretched lengths.

Two cases (docs/notes.md, section 3 for the cable law):

- **Max-min.** If some tensions τ ∈ [τ_min, τ_max] balance gravity at the
  requested pose X_WP (W τ = −w_g, six equations), the platform starts
  there, with the tensions of kinematics.static_tensions (the largest
  smallest tension) and the lengths that give them, l = EA d / (EA + τ).
  That is the rule of every closed-loop run.
- **Geometrico-static.** Otherwise (generically for m < 6 cables: a
  suspended, under-constrained platform hangs in a pose that its cable
  lengths decide, and six equations cannot be met at a pose chosen freely)
  the platform starts at the nearest pose where the cables can hold it.
  First, the pose closest to the request, ‖δp‖² + (L ‖δθ‖)² least with L
  the platform's half-diagonal, at which some τ ∈ [τ_min, τ_max] balance
  gravity: the six pose unknowns by least squares, the balance as a
  penalty of growing weight, the tensions at each pose by a bounded linear
  least squares (variable projection); where they are not unique there,
  the max-min ones. Then the lengths that give those tensions there, and
  the equilibrium of the elastic cables at those lengths polished by
  Newton's method on the six equations of the net wrench (least-norm
  steps, so a neutral direction stays put): that pose and its tensions are
  the start. The equilibrium must be stable: the stiffness −∂w/∂(δθ, δp),
  the Hessian of the potential energy there, has no negative eigenvalue
  (zero ones are neutral directions, e.g. the yaw of a platform on one
  cable).

Refused in one line (ConfigError, naming the field): no pose near the
request can be held (the equilibrium found is more than NEAR_FRACTION of
the frame's diagonal or NEAR_DEG away from it, or outside the frame: the box
of the exit points grown by the platform's size, down to the floor), or the
equilibrium found is unstable.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from scipy.optimize import least_squares, lsq_linear

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import (
    GRAVITY_W,
    cable_lengths,
    gravity_wrench,
    static_tensions,
    unstretched_lengths,
    wrench_matrix,
    xyz_rxyz_deg_from_pose,
)
from cdpr_drake.model.robot import Robot

# How far from the request a geometrico-static start may be: this fraction
# of the frame box's diagonal (frame_box), and this angle.
NEAR_FRACTION = 0.25
NEAR_DEG = 45.0

# Function evaluations of each least-squares pass of nearest_held_pose: a
# request far from any pose the cables hold gives up after this.
MAX_EVALUATIONS = 200

# The start's two ways, in Statics.method.
MAXMIN = "maxmin"
GEOMETRICO_STATIC = "geometrico-static"


@dataclasses.dataclass(frozen=True)
class Statics:
    """The platform at rest: its pose X_WP, the unstretched lengths (m) and
    the tensions (m) that hold it there, and how they were found (MAXMIN at
    the requested pose, or GEOMETRICO_STATIC near it)."""

    X_WP: RigidTransform
    lengths: np.ndarray
    tensions: np.ndarray
    method: str

    def offset_from(self, X_WP: RigidTransform) -> tuple[float, float]:
        """(distance in m, angle in degrees) from X_WP to this pose."""
        X = X_WP.InvertAndCompose(self.X_WP)
        angle = X.rotation().ToAngleAxis().angle()
        return float(np.linalg.norm(X.translation())), float(np.degrees(angle))


def rotation_from_vector(theta) -> RotationMatrix:
    """exp([θ]×), Rodrigues' formula (the identity for θ = 0)."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    if angle < 1e-12:
        return RotationMatrix()
    k = theta / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return RotationMatrix(np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K)


def perturbed(X_WP: RigidTransform, z) -> RigidTransform:
    """X_WP moved by z = [δθ (a rotation about P's origin, in W); δp (in W)]."""
    R = rotation_from_vector(z[:3]) @ X_WP.rotation()
    return RigidTransform(R, X_WP.translation() + np.asarray(z[3:6], dtype=float))


def cable_tensions(robot: Robot, X_WP: RigidTransform, lengths) -> np.ndarray:
    """The cable law at rest: τ_i = max(0, (EA_i / l_i)(d_i − l_i))."""
    l = np.asarray(lengths, dtype=float)
    d = cable_lengths(robot, X_WP)
    return np.maximum(0.0, robot.EA / l * (d - l))


def net_wrench(
    robot: Robot, X_WP: RigidTransform, lengths, gravity_W=GRAVITY_W
) -> np.ndarray:
    """The wrench [torque; force] about P's origin, in W, of the elastic
    cables at `lengths` and gravity, on the platform at rest at X_WP."""
    tau = cable_tensions(robot, X_WP, lengths)
    return wrench_matrix(robot, X_WP) @ tau + gravity_wrench(robot, X_WP, gravity_W)


def stiffness(robot: Robot, X_WP: RigidTransform, lengths, gravity_W=GRAVITY_W):
    """K = −∂w/∂z at X_WP (6 × 6, central differences, symmetrised), z as
    in `perturbed`: at an equilibrium, the Hessian of the potential energy."""
    h = 1e-7 * max(1.0, float(np.linalg.norm(robot.platform_size)))
    K = np.empty((6, 6))
    for j in range(6):
        dz = np.zeros(6)
        dz[j] = h
        w_plus = net_wrench(robot, perturbed(X_WP, dz), lengths, gravity_W)
        w_minus = net_wrench(robot, perturbed(X_WP, -dz), lengths, gravity_W)
        K[:, j] = -(w_plus - w_minus) / (2 * h)
    return (K + K.T) / 2


def nearest_held_pose(
    robot: Robot,
    X_near: RigidTransform,
    tau_min: float = 1.0,
    tau_max: float | None = None,
    gravity_W=GRAVITY_W,
):
    """The pose nearest X_near (‖δp‖² + (L ‖δθ‖)², L the platform's
    half-diagonal) where some tensions in [tau_min, tau_max] balance
    gravity, from X_near (see the module doc). Returns (X_WP, tensions), or
    None if the search finds none."""
    tau_max = robot.max_tension if tau_max is None else tau_max
    weight = robot.mass * float(np.linalg.norm(gravity_W))
    L = max(float(np.linalg.norm(robot.platform_size)) / 2, 1e-3)
    # Pose unknowns y = [δθ L; δp], wrench rows in units of the weight.
    col_scale = np.concatenate([[1.0 / L] * 3, [1.0] * 3])
    row_scale = np.concatenate([[1.0 / (weight * L)] * 3, [1.0 / weight] * 3])
    bounds = (tau_min / weight, tau_max / weight)

    def best_tensions(X):
        """The bounded tensions (in weights) nearest to balancing gravity
        at X, and what is left unbalanced."""
        W = wrench_matrix(robot, X) * (row_scale[:, None] * weight)
        b = -gravity_wrench(robot, X, gravity_W) * row_scale
        x = lsq_linear(W, b, bounds=bounds, method="bvls", tol=1e-14).x
        return x, W @ x - b

    # The tensions are solved for at each pose (a bounded linear least
    # squares), so that the search is over the six pose unknowns alone; the
    # balance is a penalty of growing weight, each solve from the last.
    y = np.zeros(6)
    for penalty in (1e2, 1e4, 1e6):
        y = least_squares(
            lambda y, k=penalty: np.concatenate(
                [k * best_tensions(perturbed(X_near, y * col_scale))[1], y]
            ),
            y,
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            max_nfev=MAX_EVALUATIONS,
        ).x
    X = perturbed(X_near, y * col_scale)
    x, unbalanced = best_tensions(X)
    if np.max(np.abs(unbalanced)) > 1e-8:
        return None
    # Where the tensions are not unique there (more cables than the pose
    # needs, or cables through one point), the max-min ones.
    tau = static_tensions(robot, X, tau_min, tau_max, gravity_W=gravity_W)
    return X, (x * weight if tau is None else tau)


def elastic_equilibrium(
    robot: Robot, X_start: RigidTransform, lengths, gravity_W=GRAVITY_W
):
    """The pose near X_start where the elastic cables at `lengths` and
    gravity balance: Newton's method on the six equations of the net wrench
    (in units of the platform's weight), each step the least-norm solution
    of the linearised equations, so that a neutral direction (no stiffness,
    as the yaw of a platform on one cable) is left as it is. Returns (X_WP,
    the largest residual in N and N m)."""
    weight = robot.mass * float(np.linalg.norm(gravity_W))
    L = max(float(np.linalg.norm(robot.platform_size)) / 2, 1e-3)
    row_scale = np.concatenate([[1.0 / (weight * L)] * 3, [1.0 / weight] * 3])
    col_scale = np.concatenate([[1.0 / L] * 3, [1.0] * 3])
    X = X_start
    for _ in range(30):
        F = net_wrench(robot, X, lengths, gravity_W) * row_scale
        if np.max(np.abs(F)) < 1e-14:
            break
        # K = −∂w/∂z, in the scaled units: the Jacobian of F is −K.
        J = -stiffness(robot, X, lengths, gravity_W) * row_scale[:, None] * col_scale
        step = np.linalg.lstsq(J, -F, rcond=1e-10)[0]
        X = perturbed(X, step * col_scale)
    return X, float(np.max(np.abs(net_wrench(robot, X, lengths, gravity_W))))


def frame_box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the box of the exit points, grown by the platform's size
    on every side and down to the floor (z = 0)."""
    r = float(np.linalg.norm(robot.platform_size))
    lo = robot.p_WA.min(axis=0) - r
    hi = robot.p_WA.max(axis=0) + r
    lo[2] = min(lo[2], 0.0)
    return lo, hi


def _describe(X: RigidTransform) -> str:
    xyz, rxyz = xyz_rxyz_deg_from_pose(X)
    return f"xyz {np.round(xyz, 4).tolist()} m, rxyz {np.round(rxyz, 2).tolist()} deg"


def hold_platform(
    robot: Robot,
    X_WP: RigidTransform,
    tau_min: float = 1.0,
    field: str = "initial_pose",
    gravity_W=GRAVITY_W,
) -> Statics:
    """The platform at rest at X_WP with max-min tensions ≥ tau_min if the
    cables can hold it there (the module docstring's first case, the same
    operations as kinematics.pretensioned_lengths), else at the nearest
    stable equilibrium (its second case). Bad input is refused naming
    `field`."""
    R, p = X_WP.rotation().matrix(), X_WP.translation()
    d = np.linalg.norm(p + robot.p_PB @ R.T - robot.p_WA, axis=1)
    for i in np.flatnonzero(d < 1e-6):
        raise ConfigError(
            f"{field}: cable {i + 1}'s anchor point is at its exit point there; "
            "expected a cable of non-zero length"
        )
    if tau_min >= robot.max_tension:
        raise ConfigError(
            f"{field}: the pretension of {tau_min:g} N is not below the cables' "
            f"limit of {robot.max_tension:g} N (robot max_tension_N); expected a "
            "robot whose cables can take it"
        )
    tau = static_tensions(robot, X_WP, tau_min=tau_min)
    if tau is not None:
        return Statics(X_WP, unstretched_lengths(robot, X_WP, tau), tau, MAXMIN)
    found = nearest_held_pose(robot, X_WP, tau_min, gravity_W=gravity_W)
    if found is None:
        raise ConfigError(
            f"{field}: no pose near {_describe(X_WP)} where the cables of "
            f"{robot.name} hold the platform with tensions between {tau_min:g} "
            f"and {robot.max_tension:g} N"
        )
    X_held, tau_held = found
    lengths = unstretched_lengths(robot, X_held, tau_held)
    X_eq, residual = elastic_equilibrium(robot, X_held, lengths, gravity_W)
    weight = robot.mass * float(np.linalg.norm(gravity_W))
    lo, hi = frame_box(robot)
    p = X_eq.translation()
    held = Statics(
        X_eq, lengths, cable_tensions(robot, X_eq, lengths), GEOMETRICO_STATIC
    )
    distance, angle = held.offset_from(X_WP)
    near = distance <= NEAR_FRACTION * np.linalg.norm(hi - lo) and angle <= NEAR_DEG
    if residual > 1e-6 * weight or np.any(p < lo) or np.any(p > hi) or not near:
        raise ConfigError(
            f"{field}: the cables of {robot.name} hold the platform nowhere "
            f"near {_describe(X_WP)} inside the frame (the nearest pose found "
            f"is {1e3 * distance:.0f} mm and {angle:.0f} deg away)"
        )
    K = stiffness(robot, X_eq, lengths, gravity_W)
    eig = np.linalg.eigvalsh(K)
    if eig.min() < -1e-6 * max(1.0, np.abs(eig).max()):
        raise ConfigError(
            f"{field}: the nearest pose where the cables of {robot.name} hold "
            f"the platform, {_describe(X_eq)}, is an unstable equilibrium"
        )
    return held
