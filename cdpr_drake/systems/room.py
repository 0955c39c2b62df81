"""RoomMonitor: the room's checks each control period (model/room.py).

The platform meeting the floor or the frame ends the run as failed: the
update raises RoomCollision with the sentence, which the Simulator passes on
and the run harness records as the run's failure (an EventStatus.Failed
returned from a LeafSystem's own event crashes pydrake 1.58's Simulator).
Interference (cable against cable, cable through the platform) is logged,
not simulated.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus

from cdpr_drake.common.errors import positive_number
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.room import Room, clearances, collision, interfering, pairs
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem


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

    Each check that finds a pair newly interfering adds a line to
    `warnings` ("t = 1.24 s: C1-C3 1.1 mm apart"); they belong to the
    system, not to a context. A platform that meets the floor or the frame
    fails the check (and the run): RoomCollision with the sentence of
    model.room.collision, which `failure` keeps.
    """

    def __init__(self, robot: Robot, period: float, room: Room | None = None):
        super().__init__()
        self.robot = robot
        self.room = room or Room.of(robot)
        self.period = positive_number(period, "period")
        self.pairs = pairs(robot)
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
        reason = collision(self.robot, X_WP, self.room)
        if reason is not None:
            self.failure = f"{reason} at t = {context.get_time():.2f} s"
            raise RoomCollision(self.failure)
        values = clearances(self.robot, X_WP, which=self.pairs)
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
        return interfering(self.robot, self.room, values, which=self.pairs)
