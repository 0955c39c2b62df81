"""RoomMonitor: the room's checks each control period (model/room.py).

The platform meeting the floor or the frame ends the run as failed: the
update raises RoomCollision with the sentence, which the Simulator passes on
and the run harness records as the run's failure (an EventStatus.Failed
returned from a LeafSystem's own event crashes pydrake 1.58's Simulator).
Interference (cable against cable, cable through the platform) is logged,
not simulated.
"""

import itertools

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus

from cdpr_drake.common.errors import positive_number
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.room import (
    ANCHOR_MARGIN_M,
    PLATFORM_SAMPLES,
    Room,
    collision,
    interfering,
    pairs,
)
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.plant import compiled_core, core_function, packed_pose


class RoomCollision(RuntimeError):
    """The platform met the floor or the frame: the run has failed."""


class RoomMonitor(DiscreteLeafSystem):
    """The room's checks at t = k · period. Discrete.

    Input port:
      X_WP (RigidTransform): the true platform pose.
    Output port:
      interference (n): the clearance (m) of each pair of `pairs` (model.room:
        cable against cable, then each cable against the platform's box) at
        the last check, held; `interfering` names those under the room's
        clearances.

    With interference=False (a robot whose interference nobody reads: the
    paper's, add_cable_robot) a check is the floor and the frame alone, and
    the clearances stay inf.

    Each check that finds a pair newly interfering adds a line to
    `warnings` ("t = 1.24 s: C1-C3 1.1 mm apart"); they belong to the
    system, not to a context. A platform that meets the floor or the frame
    fails the check (and the run): RoomCollision with the sentence of
    model.room.collision, which `failure` keeps.
    """

    def __init__(
        self,
        robot: Robot,
        period: float,
        room: Room | None = None,
        *,
        interference: bool = True,
    ):
        super().__init__()
        self.robot = robot
        # Without: the floor and the frame only, interference held at inf.
        self.measures_interference = bool(interference)
        self.room = room or Room.of(robot)
        self.period = positive_number(period, "period")
        self.pairs = pairs(robot)
        self._pair_index = pair_index(self.pairs)
        # The box's corners about P and each pair's limit, made once.
        signs = np.array(list(itertools.product((-1, 1), repeat=3)), dtype=float)
        self._corners_P = np.ascontiguousarray(
            signs * (0.5 * np.asarray(robot.platform_size))
        )
        cable = np.array([kind == "cable" for kind, _, _ in self.pairs], dtype=bool)
        self._platform = ~cable
        self._limit = np.where(
            cable, self.room.cable_clearance_m, self.room.platform_clearance_m
        )
        core = compiled_core()
        # A build of the core from before its room function: numpy.
        self._core = core if hasattr(core, "room") else None
        self._core_outside = core_function("box_outside")
        self._frame_min = np.ascontiguousarray(self.room.frame_min_W, dtype=float)
        self._frame_max = np.ascontiguousarray(self.room.frame_max_W, dtype=float)
        self.names = [
            f"C{i + 1}-C{j + 1}" if kind == "cable" else f"C{i + 1}-platform"
            for kind, i, j in self.pairs
        ]
        self.warnings: list[str] = []
        self.failure: str | None = None
        self._active: set[str] = set()
        self.X_WP_input = self.DeclareAbstractInputPort(
            "X_WP", AbstractValue.Make(RigidTransform())
        )
        n = len(self.pairs)
        self._state = self.DeclareDiscreteState(np.full(n, np.inf))
        self.interference_output = self.DeclareStateOutputPort(
            "interference", self._state
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._check)

    def _check(self, context, discrete_state):
        X_WP = self.X_WP_input.Eval(context)
        reason = collision(self.robot, X_WP, self.room) if self._out(X_WP) else None
        if reason is not None:
            self.failure = f"{reason} at t = {context.get_time():.2f} s"
            raise RoomCollision(self.failure)
        if not self.measures_interference:
            return EventStatus.Succeeded()
        values = clearances_batch(self.robot, X_WP, self._pair_index, self._core)
        discrete_state.get_mutable_vector(self._state).SetFromVector(values)
        found = self.interfering(values)
        now = {name for name, _ in found}
        for name, d in found:
            if name not in self._active:
                self.warnings.append(
                    f"t = {context.get_time():.2f} s: {name} {1e3 * d:.1f} mm apart"
                )
        self._active = now
        return EventStatus.Succeeded()

    def interfering(self, values) -> list[tuple[str, float]]:
        """(name, clearance) of the pairs under the room's clearances."""
        v = np.asarray(values, dtype=float)
        with np.errstate(invalid="ignore"):
            near = (v < self._limit) | (self._platform & (v <= self._limit))
        if not np.any(near & np.isfinite(v)):  # the usual check: none, at once
            return []
        return interfering(self.robot, self.room, values, which=self.pairs)

    def _out(self, X_WP) -> bool:
        """Whether a corner of the platform's box is below the floor or
        outside the frame (model.room.collision's test, its corners computed
        the same way); collision then says how."""
        room = self.room
        if self._core_outside is not None:
            return self._core_outside(
                X_WP.GetAsMatrix34().T,
                self._corners_P,
                room.floor_z_m,
                self._frame_min,
                self._frame_max,
            )
        corners = X_WP.translation() + self._corners_P @ X_WP.rotation().matrix().T
        return bool(
            corners[:, 2].min() < room.floor_z_m
            or (room.frame_min_W - corners[:, :2].min(axis=0)).max() > 0.0
            or (corners.max(axis=0) - room.frame_max_W).max() > 0.0
        )


def pair_index(which) -> tuple:
    """The pairs of model.room.pairs as index arrays for clearances_batch:
    (positions, i, j) of the cable pairs, (positions, i) of the platform
    pairs, their number, and the compiled core's form of them."""
    cables = [(k, i, j) for k, (kind, i, j) in enumerate(which) if kind == "cable"]
    boxes = [(k, i) for k, (kind, i, _) in enumerate(which) if kind != "cable"]
    c = np.array(cables, dtype=int).reshape(-1, 3).T
    b = np.array(boxes, dtype=int).reshape(-1, 2).T
    # The compiled core's form: the cable numbers as floats, i's then j's.
    compiled = (np.concatenate([c[1], c[2]]).astype(float), b[1].astype(float))
    return c, b, len(which), compiled


def clearances_batch(
    robot: Robot, X_WP: RigidTransform, index, core=None
) -> np.ndarray:
    """model.room.clearances for the pairs of `index` (pair_index), every
    pair at once: the same formulas on arrays of x, y and z components (so
    equal to rounding), for the check of every control period.

    Speed: the per-pair form calls numpy a dozen times a pair on 3-vectors,
    several times the rest of a control period for an 8-cable robot. With
    `core` (the compiled cdpr_drake.systems.cable_core) the pairs' loops run
    there, the same formulas."""
    (k_c, i_c, j_c), (k_p, i_p), n = index[:3]
    if core is not None:
        return _clearances_compiled(robot, X_WP, index, core)
    R = X_WP.rotation().matrix()
    p_WP = X_WP.translation()
    # Components first (3 × m): each formula below is one numpy call for
    # every pair at once.
    B = (p_WP + robot.p_PB @ R.T).T
    C = robot.p_WF.T
    out = np.empty(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        # Cable against cable: the clamped closest points of two segments.
        P0, Q0 = C[:, i_c], C[:, j_c]
        d1, d2, r = B[:, i_c] - P0, B[:, j_c] - Q0, P0 - Q0
        a, e = _dot(d1, d1), _dot(d2, d2)
        f, c, b = _dot(d2, r), _dot(d1, r), _dot(d1, d2)
        denom = a * e - b * b
        s = np.where(
            denom > 1e-18 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0
        )
        t = (b * s + f) / e
        low, high = t < 0.0, t > 1.0
        s = np.where(
            low,
            np.clip(-c / a, 0.0, 1.0),
            np.where(high, np.clip((b - c) / a, 0.0, 1.0), s),
        )
        t = np.where(low, 0.0, np.where(high, 1.0, t))
        gap = P0 + s * d1 - (Q0 + t * d2)
        out[k_c] = np.sqrt(_dot(gap, gap))
        # Cable against the platform's box, sampled along the cable from
        # ANCHOR_MARGIN_M off its anchor, in P.
        span = C[:, i_p] - B[:, i_p]
        length = np.sqrt(_dot(span, span))
        start = np.where(length > 0, np.minimum(ANCHOR_MARGIN_M / length, 1.0), 1.0)
        steps = np.arange(PLATFORM_SAMPLES) / (PLATFORM_SAMPLES - 1)
        along = start[:, None] + (1.0 - start)[:, None] * steps  # (m, samples)
        base = R.T @ (B[:, i_p] - p_WP[:, None])  # anchors in P
        span_P = R.T @ span
        half = 0.5 * np.asarray(robot.platform_size)
        square = 0.0
        for k in range(3):
            q = base[k][:, None] + along * span_P[k][:, None]
            outside = np.maximum(np.abs(q) - half[k], 0.0)
            square = square + outside * outside
        out[k_p] = np.sqrt(square).min(axis=1)
    return out


def _dot(u, v):
    """Column-wise dot products of two 3 × n arrays."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _clearances_compiled(robot: Robot, X_WP: RigidTransform, index, core):
    (k_c, i_c, j_c), (k_p, i_p), n = index[:3]
    cables, boxes = index[3]
    values = np.empty(n)
    core.room(
        np.ascontiguousarray(robot.p_WF, dtype=float),
        np.ascontiguousarray(robot.p_PB, dtype=float),
        packed_pose(X_WP),
        cables,
        boxes,
        0.5 * np.asarray(robot.platform_size, dtype=float),
        ANCHOR_MARGIN_M,
        PLATFORM_SAMPLES,
        values,
    )
    out = np.empty(n)
    out[k_c] = values[: len(k_c)]
    out[k_p] = values[len(k_c) :]
    return out
