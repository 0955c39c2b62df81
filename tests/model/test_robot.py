"""Robot schema: the default robot loads, and bad robots are refused with one
line that names the field."""

import dataclasses
import itertools

import numpy as np
import pytest

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg, static_tensions
from cdpr_drake.model.pose import PoseConfig
from cdpr_drake.model.robot import (
    DemoProfileConfig,
    Robot,
    builtin_robots,
    load_robot,
    load_robot_config,
)

X_WP0 = pose_from_xyz_rxyz_deg([0.202, 0.118, 0.268], [-18, 10, 4])
X_WPd = pose_from_xyz_rxyz_deg([-0.11, -0.20, 0.366], [13, -20, 33])


def test_acrobot_loads_with_the_paper_values():
    robot = load_robot("acrobot")
    assert "acrobot" in builtin_robots()
    assert robot.num_cables == 8
    assert robot.mass == 3.5
    np.testing.assert_allclose(np.ptp(robot.p_PB, axis=0), [0.18, 0.17, 0.07])
    np.testing.assert_allclose(robot.p_PB.mean(axis=0), 0.0, atol=3e-3)
    np.testing.assert_allclose(robot.p_WA[:, 2], 1.165)
    # The frame is centred on the world origin (CASPR's x, y shifted 0.5675).
    lo, hi = robot.p_WA[:, :2].min(axis=0), robot.p_WA[:, :2].max(axis=0)
    np.testing.assert_allclose((lo + hi) / 2, 0.0, atol=1e-12)


def _holding_sets(robot, X):
    return {
        tuple(i + 1 for i in S)
        for S in itertools.combinations(range(8), 6)
        if static_tensions(robot, X, 0.0, cables=list(S)) is not None
    }


def test_geometry_gives_the_papers_slack_transfer():
    """docs/notes.md, section 4: cables 3–8 alone hold the platform at the initial
    pose, and at the desired pose every holding six-cable set contains C1 and
    C2, one of them {1,2,3,4,7,8} leaving out C5 and C6."""
    robot = load_robot()
    assert (3, 4, 5, 6, 7, 8) in _holding_sets(robot, X_WP0)
    desired = _holding_sets(robot, X_WPd)
    assert desired and all({1, 2} <= set(S) for S in desired)
    assert (1, 2, 3, 4, 7, 8) in desired


def _bad(**fields):
    config = dataclasses.replace(load_robot_config("acrobot"), **fields)
    with pytest.raises(ConfigError) as info:
        Robot.from_config(config)
    message = str(info.value)
    assert "\n" not in message
    return message


A = load_robot().p_WA.tolist()
B = load_robot().p_PB.tolist()


@pytest.mark.parametrize(
    "fields, needle",
    [
        (dict(exit_points_W=[], anchor_points_P=[]), "at least 1 cable, got 0"),
        (dict(anchor_points_P=B[:7]), "anchor_points_P: expected shape 8×3"),
        (dict(exit_points_W=[p[:2] for p in A]), "exit_points_W: expected shape"),
        (dict(mass_kg=0.0), "mass_kg: expected a positive"),
        (dict(mass_kg=-3.5), "mass_kg"),
        (dict(mass_kg=float("nan")), "mass_kg"),
        (dict(cable_EA_N=[0.0]), "cable_EA_N: expected positive"),
        (dict(cable_EA_N=[5e3, 5e3]), "cable_EA_N: expected 1 or 8"),
        (dict(cable_damping_Ns_per_m=[-1.0]), "cable_damping_Ns_per_m"),
        (dict(inertia_P_about_com=[[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        (dict(inertia_P_about_com=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "positive"),
        (dict(inertia_P_about_com=[[1, 0, 0], [0, 1, 0], [0, 0, 5]]), "triangle"),
        (dict(com_P=[0.0, float("inf"), 0.0]), "com_P: expected finite"),
        (
            # Level, with B3 at A3.
            dict(initial_pose=PoseConfig(xyz=list(np.subtract(A[2], B[2])))),
            "robot.anchor_points_P: cable 3's anchor point is at its exit point",
        ),
        (dict(initial_pose=PoseConfig(xyz=[0, 0, 0.5], rxyz_deg=[0])), "initial_pose"),
        (dict(plant_demo=DemoProfileConfig(first_cables=[9])), "first_cables"),
        (dict(plant_demo=DemoProfileConfig(second_m=-0.01)), "second_m"),
        (dict(plant_demo=DemoProfileConfig(move_m=[0.0, 1.0])), "move_m"),
        (dict(platform_size_m=[0.1, 0.0, 0.1]), "platform_size_m"),
    ],
)
def test_bad_robots_are_refused_with_one_line(fields, needle):
    assert needle in _bad(**fields)


def test_bad_yaml_and_missing_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass_kg: heavy\n")
    with pytest.raises(ConfigError, match="mass_kg"):
        load_robot(str(bad))
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("mass: 3.5\n")
    with pytest.raises(ConfigError, match="mass"):
        load_robot(str(unknown))
    with pytest.raises(ConfigError, match="cannot read"):
        load_robot(str(tmp_path / "nope.yaml"))
    with pytest.raises(ConfigError, match="acrobot"):
        load_robot("no_such_robot")


def test_per_cable_values_broadcast():
    robot = load_robot().with_changes(cable_EA_N=[1e4] * 8)
    np.testing.assert_array_equal(robot.EA, 1e4)
    assert load_robot().EA.shape == (8,)


def test_any_number_of_cables_and_shared_points_load():
    """One cable, six, eight; exit points and anchor points that several
    cables share: all robots. Only a cable of zero length is refused."""
    # ACROBOT without its plant demo profile, which names cables 1-6.
    config = dataclasses.replace(load_robot_config("acrobot"), plant_demo=None)
    one = Robot.from_config(
        dataclasses.replace(config, exit_points_W=A[:1], anchor_points_P=B[:1])
    )
    assert one.num_cables == 1 and one.EA.shape == (1,)
    six = Robot.from_config(
        dataclasses.replace(config, exit_points_W=A[:6], anchor_points_P=B[:6])
    )
    assert six.num_cables == 6
    shared = Robot.from_config(
        dataclasses.replace(
            config,
            exit_points_W=[A[0], A[0]] + A[2:],
            anchor_points_P=[B[0]] * 8,
        )
    )
    np.testing.assert_array_equal(shared.p_WA[0], shared.p_WA[1])
    assert shared.num_cables == 8


def test_the_robot_file_gives_the_default_start():
    """ACROBOT's file holds the paper's initial pose and the plant demo's
    profile; a robot file without them has None."""
    robot = load_robot("acrobot")
    assert robot.initial_pose.xyz == [0.202, 0.118, 0.268]
    assert robot.initial_pose.rxyz_deg == [-18.0, 10.0, 4.0]
    demo = robot.config.plant_demo
    assert (demo.first_cables, demo.first_m) == ([1, 2], 0.04)
    assert (demo.second_cables, demo.second_m) == ([5, 6], 0.03)
    assert demo.move_m == [0.03, -0.03, 0.03]
    bare = Robot.from_config(dataclasses.replace(robot.config, initial_pose=None))
    assert bare.initial_pose is None
