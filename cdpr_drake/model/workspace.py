"""Static feasible and wrench-feasible workspaces, and the choice of τ_t.

A pose X_WP is *wrench-feasible* for a set of external wrenches {w_e} if, for
every w_e, some tensions τ ∈ [τ_lb, τ_max]ᵐ hold the platform still:

    W(X_WP) τ + w_g(X_WP) + w_e = 0,

with W the wrench matrix and w_g gravity's wrench, both [torque; force] about
P's origin, in W (cdpr_drake.kinematics). The *static feasible workspace*
(SFW) is the case {w_e} = {0}: gravity alone. The *wrench-feasible workspace*
(WFW) takes a box of ± forces and torques; checking its vertices suffices,
because the set of wrenches that bounded tensions can balance, {−W τ}, is a
zonotope (convex), so it contains the box if it contains its vertices.

Each check is a linear-programming feasibility problem (scipy's linprog,
HiGHS). A workspace is traced on a grid of cell centres over a box, at one
orientation or over a set of orientations (a point counts only if every
orientation is feasible there); its volume is the number of feasible cells
times the cell volume.

The tension threshold τ_t of the TCA (paper Sec. III) is "a tension feasible
for every cable no matter the pose": the paper picks the lower bound τ_lb of
an SFW that contains the task. `largest_feasible_tau_lb` computes the largest
such τ_lb for a list of poses exactly, by one LP per pose (maximise the
smallest tension), instead of tracing workspaces at trial values.
"""

import dataclasses
import itertools
import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.trajectories import PiecewisePose
from scipy.optimize import linprog

from cdpr_drake.common.errors import ConfigError, finite_number
from cdpr_drake.model.kinematics import GRAVITY_W, gravity_wrench, wrench_matrix
from cdpr_drake.model.robot import Robot


def _tension_bounds(robot: Robot, tau_lb, tau_max) -> tuple[float, float]:
    tau_lb = finite_number(tau_lb, "tau_lb")
    tau_max = (
        robot.max_tension if tau_max is None else finite_number(tau_max, "tau_max")
    )
    if tau_lb < 0:
        raise ConfigError(f"tau_lb: expected a tension ≥ 0 N, got {tau_lb}")
    if tau_max <= tau_lb:
        raise ConfigError(f"tau_max: expected more than tau_lb ({tau_lb} N)")
    return tau_lb, tau_max


def wrench_box(force_N=(0.0, 0.0, 0.0), torque_Nm=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The vertices (k × 6, [torque; force] in W) of the box of external
    wrenches |t_j| ≤ torque_Nm[j], |f_j| ≤ force_N[j]. Zero half-widths add
    no vertices, so a box of 3 forces has 8 vertices; an empty box is the
    single wrench 0 (the SFW)."""
    half = np.concatenate(
        [
            np.asarray(torque_Nm, dtype=float).reshape(3),
            np.asarray(force_N, dtype=float).reshape(3),
        ]
    )
    if not np.all(np.isfinite(half)) or np.any(half < 0):
        raise ConfigError("wrench box: expected half-widths ≥ 0, finite")
    axes = np.flatnonzero(half > 0)
    vertices = np.zeros((2 ** len(axes), 6))
    for row, signs in enumerate(itertools.product((-1.0, 1.0), repeat=len(axes))):
        vertices[row, axes] = np.asarray(signs) * half[axes]
    return vertices


def _max_min_tension(W, b, tau_max) -> float:
    """The largest t such that some τ with t ≤ τ ≤ tau_max solves W τ = b
    (−inf if none with τ ≥ 0 does). One LP in [τ; t]."""
    m = W.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0
    res = linprog(
        c,
        A_ub=np.hstack([-np.eye(m), np.ones((m, 1))]),
        b_ub=np.zeros(m),
        A_eq=np.hstack([W, np.zeros((6, 1))]),
        b_eq=b,
        bounds=[(0.0, tau_max)] * m + [(0.0, tau_max)],
        method="highs",
    )
    return float(res.x[-1]) if res.status == 0 else -math.inf


def _feasible(W, b, tau_lb, tau_max) -> bool:
    """Is there τ ∈ [tau_lb, tau_max]ᵐ with W τ = b? One feasibility LP."""
    m = W.shape[1]
    res = linprog(
        np.zeros(m),
        A_eq=W,
        b_eq=b,
        bounds=[(tau_lb, tau_max)] * m,
        method="highs",
    )
    return res.status == 0


def is_wrench_feasible(
    robot: Robot,
    X_WP: RigidTransform,
    wrenches=None,
    tau_lb: float = 0.0,
    tau_max: float | None = None,
    gravity_W=GRAVITY_W,
) -> bool:
    """True if, for every external wrench w_e in `wrenches` (k × 6,
    [torque; force] about P's origin in W; None: only 0, the SFW), tensions in
    [tau_lb, tau_max] (default: the robot's max_tension) balance gravity and
    w_e at X_WP."""
    tau_lb, tau_max = _tension_bounds(robot, tau_lb, tau_max)
    W = wrench_matrix(robot, X_WP)
    w_g = gravity_wrench(robot, X_WP, gravity_W)
    wrenches = np.zeros((1, 6)) if wrenches is None else np.atleast_2d(wrenches)
    return all(_feasible(W, -(w_g + w_e), tau_lb, tau_max) for w_e in wrenches)


def is_static_feasible(
    robot: Robot,
    X_WP: RigidTransform,
    tau_lb: float = 0.0,
    tau_max: float | None = None,
    gravity_W=GRAVITY_W,
) -> bool:
    """True if tensions in [tau_lb, tau_max] hold the platform still at X_WP
    under gravity alone (X_WP is in the SFW)."""
    return is_wrench_feasible(robot, X_WP, None, tau_lb, tau_max, gravity_W)


def _rotations(orientations) -> list[RotationMatrix]:
    if orientations is None:
        return [RotationMatrix()]
    if isinstance(orientations, RotationMatrix | RigidTransform):
        orientations = [orientations]
    out = [R.rotation() if isinstance(R, RigidTransform) else R for R in orientations]
    if not out:
        raise ConfigError("orientations: expected at least one orientation")
    return out


@dataclasses.dataclass
class Workspace:
    """A traced workspace: `feasible[i, j, k]` tells whether the cell centred
    at (x[i], y[j], z[k]) (m, in W) is feasible at every orientation."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    feasible: np.ndarray  # (nx, ny, nz) bool
    cell_size: np.ndarray  # (3,) m
    orientations: list
    tau_lb: float
    tau_max: float
    wrenches: np.ndarray  # (k, 6) the external wrench vertices; one 0: SFW
    robot_name: str = ""

    @property
    def kind(self) -> str:
        return "SFW" if not np.any(self.wrenches) else "WFW"

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.cell_size))

    @property
    def num_feasible(self) -> int:
        return int(self.feasible.sum())

    @property
    def volume(self) -> float:
        """m³: the number of feasible cells times the cell volume."""
        return self.num_feasible * self.cell_volume

    def points(self) -> np.ndarray:
        """(k, 3) the centres of the feasible cells, m."""
        i, j, k = np.nonzero(self.feasible)
        return np.column_stack([self.x[i], self.y[j], self.z[k]])


def default_bounds(robot: Robot) -> np.ndarray:
    """The box a robot's workspace lies in: the exit points' footprint and
    heights from the floor (z = 0) to the highest exit point. (2 × 3, m).
    A footprint of no width along x or y (one exit point, or all in a line)
    is widened there by the platform's size on each side."""
    lo = robot.p_WA.min(axis=0)
    hi = robot.p_WA.max(axis=0)
    flat = hi - lo < 1e-9
    pad = float(np.linalg.norm(robot.platform_size))
    lo[:2] = np.where(flat[:2], lo[:2] - pad, lo[:2])
    hi[:2] = np.where(flat[:2], hi[:2] + pad, hi[:2])
    return np.array([[lo[0], lo[1], min(0.0, lo[2])], [hi[0], hi[1], hi[2]]])


def trace_workspace(
    robot: Robot,
    orientations=None,
    tau_lb: float = 0.0,
    tau_max: float | None = None,
    resolution=20,
    bounds=None,
    wrenches=None,
    gravity_W=GRAVITY_W,
) -> Workspace:
    """Traces the SFW (wrenches None) or the WFW on a grid.

    orientations: RotationMatrix, RigidTransform or a list of them; None is
      the identity. A point is feasible only if every orientation is.
    resolution: cells per axis, one int or three.
    bounds: 2 × 3 [[x, y, z]_min, [x, y, z]_max], m; default_bounds(robot)
      if None. The grid points are the cell centres.
    """
    tau_lb, tau_max = _tension_bounds(robot, tau_lb, tau_max)
    rotations = _rotations(orientations)
    n = np.broadcast_to(np.asarray(resolution), (3,))
    if not np.all(np.equal(np.mod(n, 1), 0)) or np.any(n < 1):
        raise ConfigError(f"resolution: expected whole numbers ≥ 1, got {resolution}")
    n = n.astype(int)
    box = default_bounds(robot) if bounds is None else np.asarray(bounds, float)
    if box.shape != (2, 3) or not np.all(box[1] > box[0]):
        raise ConfigError("bounds: expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    size = (box[1] - box[0]) / n
    axes = [box[0, a] + size[a] * (np.arange(n[a]) + 0.5) for a in range(3)]
    W_e = np.zeros((1, 6)) if wrenches is None else np.atleast_2d(wrenches)
    feasible = np.zeros(tuple(n), bool)
    for index in itertools.product(*(range(k) for k in n)):
        p = [axes[a][index[a]] for a in range(3)]
        # all() stops at the first infeasible orientation.
        feasible[index] = all(
            is_wrench_feasible(
                robot, RigidTransform(R, p), W_e, tau_lb, tau_max, gravity_W
            )
            for R in rotations
        )
    return Workspace(
        x=axes[0],
        y=axes[1],
        z=axes[2],
        feasible=feasible,
        cell_size=size,
        orientations=rotations,
        tau_lb=tau_lb,
        tau_max=tau_max,
        wrenches=W_e,
        robot_name=robot.name,
    )


def straight_path(X_WP0: RigidTransform, X_WP1: RigidTransform, num=21) -> list:
    """`num` poses on the straight segment from X_WP0 to X_WP1: positions
    interpolated linearly, orientations by slerp (the 2½D VS path of a
    perfect model, paper Sec. II)."""
    if num < 2:
        raise ConfigError(f"num: expected at least 2 poses, got {num}")
    trajectory = PiecewisePose.MakeLinear([0.0, 1.0], [X_WP0, X_WP1])
    return [trajectory.GetPose(s) for s in np.linspace(0.0, 1.0, num)]


def max_min_tension(
    robot: Robot,
    X_WP: RigidTransform,
    wrenches=None,
    tau_max: float | None = None,
    gravity_W=GRAVITY_W,
) -> float:
    """The largest τ_lb for which X_WP is feasible (for every wrench in
    `wrenches`; None: gravity only), N; −inf if it is not feasible even at
    τ_lb = 0. Feasibility only shrinks as τ_lb grows, so this is where X_WP
    leaves the workspace."""
    _, tau_max = _tension_bounds(robot, 0.0, tau_max)
    W = wrench_matrix(robot, X_WP)
    w_g = gravity_wrench(robot, X_WP, gravity_W)
    wrenches = np.zeros((1, 6)) if wrenches is None else np.atleast_2d(wrenches)
    return min(_max_min_tension(W, -(w_g + w_e), tau_max) for w_e in wrenches)


def largest_feasible_tau_lb(
    robot: Robot,
    poses,
    wrenches=None,
    tau_max: float | None = None,
    gravity_W=GRAVITY_W,
) -> float:
    """The largest τ_lb for which every pose of `poses` stays in the SFW (or
    the WFW of `wrenches`): the paper's choice of τ_t (Sec. III, IV-A), N.
    −inf if some pose is infeasible even at τ_lb = 0."""
    poses = list(poses)
    if not poses:
        raise ConfigError("poses: expected at least one pose")
    return min(max_min_tension(robot, X, wrenches, tau_max, gravity_W) for X in poses)
