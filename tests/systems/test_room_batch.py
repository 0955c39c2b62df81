"""The RoomMonitor's batch clearances (systems/room.py, in numpy and in the
compiled core) against the per-pair reference of model/room.py, on poses of
the default robot, two-cable robots with crossing and degenerate spans, and
random segments."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import Robot, RobotConfig, load_robot
from cdpr_drake.model.room import clearances, pairs
from cdpr_drake.systems.plant import compiled_core
from cdpr_drake.systems.room import clearances_batch, pair_index

RNG = np.random.default_rng(7)


# The compiled core's room function, if this build has it.
CORE = getattr(compiled_core(), "room", None) and compiled_core()


def _check(robot, X_WP):
    which = pairs(robot)
    reference = clearances(robot, X_WP, which=which)
    for core in (None, CORE):  # numpy, then the compiled core (if built)
        np.testing.assert_allclose(
            clearances_batch(robot, X_WP, pair_index(which), core),
            reference,
            rtol=1e-12,
            atol=1e-14,
        )


def test_the_default_robot_around_its_workspace():
    robot = load_robot()
    X0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])
    _check(robot, X0)
    for _ in range(100):
        dX = RigidTransform(
            RollPitchYaw(*RNG.normal(0.0, 0.4, 3)), RNG.normal(0.0, 0.15, 3)
        )
        _check(robot, X0 @ dX)


def _two_cables(exit_points, anchors):
    return Robot.from_config(
        RobotConfig(
            name="two",
            exit_points_W=exit_points,
            anchor_points_P=anchors,
            platform_size_m=[0.2, 0.2, 0.1],
            inertia_P_about_com=[[0.004, 0, 0], [0, 0.004, 0], [0, 0, 0.007]],
        )
    )


def test_crossing_parallel_and_through_the_platform():
    X = RigidTransform([0.0, 0.0, 1.0])
    # Crossing 1 mm apart; parallel (the closest points' clamp); a cable
    # leaving through the box (clearance 0).
    for exits, anchors in [
        ([[-1.0, 0.0, 2.0], [1.0, 0.0, 2.001]], [[0.1, 0.0, 0.05], [-0.1, 0.0, 0.05]]),
        ([[-1.0, 0.0, 2.0], [-1.0, 0.3, 2.0]], [[-0.1, 0.0, 0.05], [-0.1, 0.1, 0.05]]),
        ([[0.0, -1.0, 2.0], [0.0, 1.0, 2.0]], [[0.0, 0.0, -0.05], [0.0, 0.1, 0.05]]),
    ]:
        _check(_two_cables(exits, anchors), X)
    for _ in range(200):
        exits = RNG.normal(0.0, 1.0, (2, 3)) + [0.0, 0.0, 2.0]
        anchors = RNG.uniform(-0.1, 0.1, (2, 3))
        _check(_two_cables(exits.tolist(), anchors.tolist()), X)
