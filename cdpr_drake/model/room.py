"""The room the robot stands in: the platform against the floor and the
frame, and the cables against each other and the platform.

The platform is its box (robot.platform_size_m, centred on P's origin, the
robot files' convention). The floor is z = 0 (W's origin is at the centre of
the frame's floor); the frame is the box the exit points span in x and y,
up to their highest z. A platform corner below the floor or outside the
frame is a collision, which ends a run as failed (`collision`); contact is
not simulated.

Interference is a warning, not simulated wrapping: two cables (straight from
their exit points C_i, where they leave the pulleys, to B_i) closer than
`cable_clearance_m` (a cable's diameter), or a cable passing through the
platform's box other than at its own anchor. Cables that share an exit point
or an anchor point meet there by design and are not compared.
"""

import dataclasses
import itertools
import math

import numpy as np
from pydrake.math import RigidTransform

from cdpr_drake.model.robot import Robot

# The samples along a cable for its clearance from the platform's box, and
# the stretch next to its own anchor left out (its share of the box face).
PLATFORM_SAMPLES = 64
ANCHOR_MARGIN_M = 0.005


@dataclasses.dataclass(frozen=True)
class Room:
    """The floor's height and the frame's box (m, in W), and the clearances
    under which cables interfere."""

    floor_z_m: float
    frame_min_W: np.ndarray  # (x, y) of the frame's box
    frame_max_W: np.ndarray  # (x, y, z top) of the frame's box
    cable_clearance_m: float = 0.002
    platform_clearance_m: float = 0.0

    @staticmethod
    def of(robot: Robot, cable_clearance_m: float = 0.002) -> "Room":
        """The room of a robot: floor at z = 0, the frame its exit points'
        (and pulleys') bounding box in x and y, up to the highest."""
        points = np.vstack([robot.p_WA, robot.p_WF])
        return Room(
            floor_z_m=0.0,
            frame_min_W=points[:, :2].min(axis=0),
            frame_max_W=np.array([*points[:, :2].max(axis=0), points[:, 2].max()]),
            cable_clearance_m=cable_clearance_m,
        )


def platform_corners_W(robot: Robot, X_WP: RigidTransform) -> np.ndarray:
    """The 8 corners of the platform's box in W."""
    half = 0.5 * np.asarray(robot.platform_size)
    signs = np.array(list(itertools.product((-1, 1), repeat=3)), dtype=float)
    return X_WP.translation() + (signs * half) @ X_WP.rotation().matrix().T


def collision(robot: Robot, X_WP: RigidTransform, room: Room) -> str | None:
    """One sentence if the platform's box meets the floor or leaves the
    frame at X_WP, else None."""
    corners = platform_corners_W(robot, X_WP)
    low = float(corners[:, 2].min())
    if low < room.floor_z_m:
        return (
            f"the platform hit the floor: a corner of its box is "
            f"{1e3 * (room.floor_z_m - low):.0f} mm below it"
        )
    out_low = room.frame_min_W - corners[:, :2].min(axis=0)
    out_high = corners.max(axis=0) - room.frame_max_W
    beyond = max(float(out_low.max()), float(out_high.max()))
    if beyond > 0.0:
        return (
            f"the platform hit the frame: a corner of its box is "
            f"{1e3 * beyond:.0f} mm outside it"
        )
    return None


def _segment_distance(p0, p1, q0, q1) -> float:
    """The least distance between segments p0p1 and q0q1 (clamped closest
    points of the two lines)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-18 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return float(np.linalg.norm(p0 + s * d1 - (q0 + t * d2)))


def pairs(robot: Robot) -> list[tuple[str, int, int]]:
    """The pairs that `clearances` measures, in its order: ("cable", i, j)
    for i < j not sharing an exit or anchor point, then ("platform", i, -1)
    for each cable i (cables numbered from 0)."""
    m = robot.num_cables
    out = []
    for i, j in itertools.combinations(range(m), 2):
        shared = np.allclose(robot.p_WF[i], robot.p_WF[j]) or np.allclose(
            robot.p_PB[i], robot.p_PB[j]
        )
        if not shared:
            out.append(("cable", i, j))
    out += [("platform", i, -1) for i in range(m)]
    return out


def clearances(robot: Robot, X_WP: RigidTransform, p_WC=None, which=None) -> np.ndarray:
    """Per pair of `pairs(robot)` (or `which`), its clearance (m): between
    two cables' straight spans C_i B_i, or between a cable (less the
    ANCHOR_MARGIN_M next to its anchor) and the platform's box, 0 where it
    passes through the box. p_WC: the exit points (default the pulleys'
    fixed points)."""
    R = X_WP.rotation().matrix()
    p_WB = X_WP.translation() + robot.p_PB @ R.T
    p_WC = robot.p_WF if p_WC is None else np.asarray(p_WC)
    half = 0.5 * np.asarray(robot.platform_size)
    out = []
    for kind, i, j in which or pairs(robot):
        if kind == "cable":
            out.append(_segment_distance(p_WC[i], p_WB[i], p_WC[j], p_WB[j]))
            continue
        span = p_WC[i] - p_WB[i]
        length = float(np.linalg.norm(span))
        start = min(ANCHOR_MARGIN_M / length, 1.0) if length > 0 else 1.0
        s = np.linspace(start, 1.0, PLATFORM_SAMPLES)
        q_P = (p_WB[i] + np.outer(s, span) - X_WP.translation()) @ R  # in P
        outside = np.maximum(np.abs(q_P) - half, 0.0)
        out.append(float(np.min(np.linalg.norm(outside, axis=1))))
    return np.array(out)


def interfering(
    robot: Robot, room: Room, values, which=None
) -> list[tuple[str, float]]:
    """(the pair's name, its clearance) of each pair of `pairs(robot)` (or
    `which`, the same pairs computed once) closer than the room's clearance:
    "C1-C3", "C2-platform"."""
    found = []
    for (kind, i, j), d in zip(which or pairs(robot), values, strict=True):
        limit = room.cable_clearance_m if kind == "cable" else room.platform_clearance_m
        if math.isfinite(d) and (d < limit or (kind == "platform" and d <= limit)):
            name = f"C{i + 1}-C{j + 1}" if kind == "cable" else f"C{i + 1}-platform"
            found.append((name, float(d)))
    return found
