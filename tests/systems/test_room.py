"""The room (model/room.py, systems/room.py): the platform against the floor
and the frame ends a run as failed with the reason; cables closer than their
clearance, or through the platform, are logged as interference. The segment
distance against brute-force sampling."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from cdpr_drake.model import room as room_model
from cdpr_drake.model.pose import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import RobotConfig, load_robot
from cdpr_drake.model.room import Room, clearances, collision, pairs, platform_corners_W
from cdpr_drake.systems.room import RoomCollision, RoomMonitor

ACROBOT = load_robot()
X0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18.0, 10.0, 4.0])


def _monitor_at(robot, X_WP, duration=0.1, room=None, interference=True):
    builder = DiagramBuilder()
    monitor = builder.AddSystem(
        RoomMonitor(robot, period=0.04, room=room, interference=interference)
    )
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WP)))
    builder.Connect(source.get_output_port(), monitor.X_WP_input)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    context = monitor.GetMyContextFromRoot(simulator.get_context())
    return monitor, monitor.interference_output.Eval(context)


def test_the_default_robot_at_its_start_is_clear():
    monitor, values = _monitor_at(ACROBOT, X0)
    assert len(values) == len(monitor.names) == len(pairs(ACROBOT))
    assert np.all(np.isfinite(values)) and np.all(values >= 0)
    assert monitor.failure is None
    assert collision(ACROBOT, X0, Room.of(ACROBOT)) is None


@pytest.mark.parametrize(
    "xyz, reason",
    [([0.2, 0.1, 0.01], "hit the floor"), ([0.6, 0.1, 0.5], "hit the frame")],
)
def test_meeting_the_floor_or_the_frame_fails_the_run(xyz, reason):
    X = RigidTransform(np.array(xyz, dtype=float))
    with pytest.raises(RoomCollision, match=reason):
        _monitor_at(ACROBOT, X)
    corners = platform_corners_W(ACROBOT, X)
    assert corners.shape == (8, 3)


@pytest.mark.parametrize("xyz", [[0.2, 0.1, 0.01], [0.6, 0.1, 0.5]])
def test_without_interference_the_floor_and_frame_still_fail_the_run(xyz):
    with pytest.raises(RoomCollision):
        _monitor_at(ACROBOT, RigidTransform(np.array(xyz)), interference=False)
    monitor, values = _monitor_at(ACROBOT, X0, interference=False)
    assert np.all(values == np.inf) and not monitor.measures_interference


def _two_cables(exit_points, anchors):
    return RobotConfig(
        name="two",
        exit_points_W=exit_points,
        anchor_points_P=anchors,
        platform_size_m=[0.2, 0.2, 0.1],
        inertia_P_about_com=[[0.004, 0, 0], [0, 0.004, 0], [0, 0, 0.007]],
    )


# A 4 × 4 × 3 m room for the two-cable robots, whose exit points span none.
ROOM = Room(0.0, np.array([-2.0, -2.0]), np.array([2.0, 2.0, 3.0]))


def test_crossing_cables_interfere_and_are_logged_once():
    from cdpr_drake.model.robot import Robot

    # Two cables from opposite corners to the opposite side of the platform:
    # they cross above it, 1 mm apart.
    config = _two_cables(
        [[-1.0, 0.0, 2.0], [1.0, 0.0, 2.001]],
        [[0.1, 0.0, 0.05], [-0.1, 0.0, 0.05]],
    )
    robot = Robot.from_config(config)
    X = RigidTransform([0.0, 0.0, 1.0])
    monitor, values = _monitor_at(robot, X, duration=0.2, room=ROOM)
    names = dict(zip(monitor.names, values, strict=True))
    assert names["C1-C2"] < 0.002
    assert monitor.interfering(values)[0][0] == "C1-C2"
    assert len([w for w in monitor.warnings if "C1-C2" in w]) == 1


def test_a_cable_through_the_platform_interferes():
    from cdpr_drake.model.robot import Robot

    # Anchored on the bottom face, leaving upwards through the box.
    robot = Robot.from_config(
        _two_cables(
            [[0.0, -1.0, 2.0], [0.0, 1.0, 2.0]], [[0.0, 0.0, -0.05], [0.0, 0.1, 0.05]]
        )
    )
    X = RigidTransform([0.0, 0.0, 1.0])
    values = clearances(robot, X)
    named = dict(zip(RoomMonitor(robot, 0.04, ROOM).names, values, strict=True))
    assert named["C1-platform"] == 0.0
    assert named["C2-platform"] > 0.0


def test_segment_distance_against_sampling():
    rng = np.random.default_rng(4)
    for _ in range(50):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        s = np.linspace(0, 1, 801)
        P = p0 + np.outer(s, p1 - p0)
        Q = q0 + np.outer(s, q1 - q0)
        brute = np.min(np.linalg.norm(P[:, None] - Q[None], axis=2))
        d = room_model._segment_distance(p0, p1, q0, q1)
        assert d <= brute + 1e-12
        assert d == pytest.approx(brute, abs=5e-3)
