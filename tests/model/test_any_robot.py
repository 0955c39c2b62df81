"""Robots of any number of cables at rest: the statics of model/statics.py
held against a linear or least-squares solve written here, for 1, 3, 4
(one shared anchor point), 6 (RoboCrane-type, shared exit points) and 8
cables; refusals in one line; servoing refused below 6 cables."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.statics import (
    GEOMETRICO_STATIC,
    MAXMIN,
    hold_platform,
    stiffness,
)

ROBOTS = Path(__file__).parents[1] / "data" / "robots"
G = np.array([0.0, 0.0, -9.81])


def _robot(name):
    return load_robot(str(ROBOTS / f"{name}.yaml"))


def _wrench_matrix(robot, X):
    """[torque about P's origin; force] in W of unit tensions, by hand."""
    R, p = X.rotation().matrix(), X.translation()
    r = robot.p_PB @ R.T  # P's origin → B_i, in W
    toward_A = robot.p_WA - (p + r)
    f = toward_A / np.linalg.norm(toward_A, axis=1)[:, None]
    return np.vstack([np.cross(r, f).T, f.T])


def _gravity(robot, X):
    r = X.rotation().matrix() @ robot.p_PScm
    f = robot.mass * G
    return np.concatenate([np.cross(r, f), f])


def _law(robot, X, lengths):
    """τ = (EA / l)(d − l) at rest, by hand."""
    R, p = X.rotation().matrix(), X.translation()
    d = np.linalg.norm(p + robot.p_PB @ R.T - robot.p_WA, axis=1)
    return robot.EA / lengths * (d - lengths)


@pytest.mark.parametrize(
    "name, m, method",
    [
        ("one_cable", 1, GEOMETRICO_STATIC),
        ("three_cables", 3, GEOMETRICO_STATIC),
        ("cable_cam", 4, GEOMETRICO_STATIC),
        ("robocrane", 6, MAXMIN),
    ],
)
def test_the_start_is_an_equilibrium_by_a_least_squares_solve(name, m, method):
    """At the start W τ = −w_g has an exact least-squares solution (a nil
    residual), the start's tensions solve it, and are that solution where it
    is unique (W of full column rank; the cable cam's four cables through
    one point leave one tension free). The lengths give those tensions by
    the cable law."""
    robot = _robot(name)
    assert robot.num_cables == m
    start = hold_platform(robot, robot.initial_pose.to_rigid_transform())
    assert start.method == method
    W, w_g = _wrench_matrix(robot, start.X_WP), _gravity(robot, start.X_WP)
    tau, *_ = np.linalg.lstsq(W, -w_g, rcond=None)
    weight = robot.mass * 9.81
    np.testing.assert_allclose(W @ tau, -w_g, atol=1e-6 * weight)
    np.testing.assert_allclose(W @ start.tensions, -w_g, atol=1e-6 * weight)
    if np.linalg.matrix_rank(W) == m:
        np.testing.assert_allclose(start.tensions, tau, rtol=1e-6, atol=1e-6 * weight)
    assert np.all(start.tensions >= 1.0 - 1e-9)
    np.testing.assert_allclose(
        _law(robot, start.X_WP, start.lengths), start.tensions, rtol=1e-9, atol=1e-9
    )


def test_one_cable_hangs_plumb_under_its_exit_point():
    """One cable: the nearest pose the cable holds has its anchor and the
    centre of mass on the vertical through the exit point, the tension the
    weight; it is the request moved horizontally by its offset and turned
    upright by its tilt, nothing more."""
    robot = _robot("one_cable")
    X0 = robot.initial_pose.to_rigid_transform()
    start = hold_platform(robot, X0)
    R, p = start.X_WP.rotation().matrix(), start.X_WP.translation()
    A = robot.p_WA[0, :2]
    np.testing.assert_allclose((p + R @ robot.p_PB[0])[:2], A, atol=1e-9)
    np.testing.assert_allclose((p + R @ robot.p_PScm)[:2], A, atol=1e-9)
    np.testing.assert_allclose(start.tensions, [robot.mass * 9.81], rtol=1e-9)
    distance, angle = start.offset_from(X0)
    np.testing.assert_allclose(distance, np.hypot(0.1, 0.05), rtol=1e-6)
    tilt = np.degrees(np.arccos(X0.rotation().matrix()[2, 2]))
    np.testing.assert_allclose(angle, tilt, rtol=1e-6)


def test_cable_cam_hangs_its_centre_of_mass_under_the_shared_anchor():
    robot = _robot("cable_cam")
    assert len({tuple(b) for b in robot.p_PB}) == 1  # one anchor for all four
    start = hold_platform(robot, robot.initial_pose.to_rigid_transform())
    R, p = start.X_WP.rotation().matrix(), start.X_WP.translation()
    np.testing.assert_allclose((p + R @ robot.p_PScm)[:2], (p + R @ robot.p_PB[0])[:2])
    assert np.all(start.tensions > 1.0)


def test_robocrane_square_wrench_matrix_gives_its_tensions():
    """Six cables, two per exit point and two per anchor point: W is square
    and invertible, so the max-min tensions are W⁻¹(−w_g)."""
    robot = _robot("robocrane")
    assert len({tuple(a) for a in robot.p_WA}) == 3
    assert len({tuple(b) for b in robot.p_PB}) == 3
    X = robot.initial_pose.to_rigid_transform()
    start = hold_platform(robot, X)
    assert start.method == MAXMIN and start.X_WP.IsExactlyEqualTo(X)
    tau = np.linalg.solve(_wrench_matrix(robot, X), -_gravity(robot, X))
    np.testing.assert_allclose(start.tensions, tau, rtol=1e-7)


@pytest.mark.parametrize("name", ["one_cable", "three_cables", "cable_cam"])
def test_the_geometrico_static_start_is_stable(name):
    """The stiffness at the start (the Hessian of the potential energy) has
    no negative eigenvalue; one cable leaves its yaw free (a zero one)."""
    robot = _robot(name)
    start = hold_platform(robot, robot.initial_pose.to_rigid_transform())
    eig = np.linalg.eigvalsh(stiffness(robot, start.X_WP, start.lengths))
    assert eig.min() > -1e-6 * np.abs(eig).max()
    if name == "one_cable":
        assert np.sum(np.abs(eig) < 1e-6 * np.abs(eig).max()) == 1


def test_acrobot_starts_at_the_requested_pose_with_max_min_tensions():
    robot = load_robot("acrobot")
    X0 = robot.initial_pose.to_rigid_transform()
    start = hold_platform(robot, X0)
    assert start.method == MAXMIN and start.X_WP.IsExactlyEqualTo(X0)
    W = _wrench_matrix(robot, X0)
    np.testing.assert_allclose(W @ start.tensions, -_gravity(robot, X0), atol=1e-8)


@pytest.mark.parametrize(
    "name, xyz, needle",
    [
        ("acrobot", [0.0, 0.0, 2.0], "near xyz [0.0, 0.0, 2.0] m"),
        ("one_cable", [0.0, 0.0, 1.95], "cable 1's anchor point is at its exit"),
    ],
)
def test_a_start_no_cable_can_give_is_refused_in_one_line(name, xyz, needle):
    robot = load_robot(name) if name == "acrobot" else _robot(name)
    with pytest.raises(ConfigError) as info:
        hold_platform(robot, pose_from_xyz_rxyz_deg(xyz, [0, 0, 0]))
    message = str(info.value)
    assert message.startswith("initial_pose: ") and needle in message
    assert "\n" not in message


@pytest.mark.parametrize("name", ["one_cable", "three_cables", "cable_cam"])
def test_servoing_six_degrees_of_freedom_on_fewer_cables_is_refused(name):
    with pytest.raises(ConfigError) as info:
        load_scenario("E4", [f"robot={ROBOTS / name}.yaml"])
    message = str(info.value)
    assert message.startswith("robot: visual servoing of the platform's 6 degrees")
    assert "needs at least 6 cables" in message and "\n" not in message
