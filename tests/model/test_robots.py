"""The shipped robots beyond ACROBOT, and the E4-type experiment on them."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from cdpr_drake.model.camera import tag_in_view
from cdpr_drake.model.kinematics import wrench_matrix
from cdpr_drake.model.robot import builtin_robots, load_robot
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.workspace import (
    is_static_feasible,
    largest_feasible_tau_lb,
    straight_path,
)
from cdpr_drake.simulation.closed_loop import simulate

SCENARIOS = {"fully_constrained_cube": "cube_E4", "cogiro": "cogiro_E4"}


def _path(scenario, num=21):
    return straight_path(
        scenario.initial_pose.to_rigid_transform(),
        scenario.desired_pose.to_rigid_transform(),
        num,
    )


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_robot_loads_and_validates(name):
    assert name in builtin_robots()
    robot = load_robot(name)
    assert robot.num_cables == 8
    assert robot.tension_sensor.max_N >= robot.max_tension


def test_fully_constrained_cube_pulls_from_top_and_bottom():
    robot = load_robot("fully_constrained_cube")
    z = robot.p_WA[:, 2]
    np.testing.assert_array_equal(z, [1.2] * 4 + [0.0] * 4)
    # Every corner of the 1.2 m cube is an exit point.
    corners = {tuple(p) for p in np.abs(robot.p_WA[:, :2])}
    assert corners == {(0.6, 0.6)}
    # Wrench closure at the centre: a strictly positive tension vector in
    # the null space, i.e. any gravity-free wrench is balanced with τ > 0.
    W = wrench_matrix(robot, RigidTransform([0.0, 0.0, 0.6]))
    assert np.linalg.matrix_rank(W) == 6
    _, _, Vt = np.linalg.svd(W)
    n = Vt[-2:].T  # ker W, 2-D
    # Some combination of the two null vectors is positive everywhere.
    angles = np.linspace(0, 2 * np.pi, 721)
    combos = n @ np.vstack([np.cos(angles), np.sin(angles)])
    assert np.any(np.all(combos > 0, axis=0))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario_is_consistent_for_its_robot(name):
    """The E4 scenario of each robot: the path is in the SFW above τ_t, the
    desired tag pose is X_CdT = (X_WP* X_PC)⁻¹ X_WT, and the tag stays in view
    (40 px inside the image) along the straight path."""
    scenario = load_scenario(SCENARIOS[name])
    robot = load_robot(scenario.robot)
    assert robot.name == name
    path = _path(scenario)
    tau_t = scenario.tca.tau_threshold_N
    assert largest_feasible_tau_lb(robot, path) > tau_t
    assert all(is_static_feasible(robot, X, tau_lb=tau_t) for X in path)
    cam = scenario.camera
    X_PC, X_WT = cam.X_PC_transform(), cam.X_WT_transform()
    X_CdT = (path[-1] @ X_PC).inverse() @ X_WT
    assert X_CdT.IsNearlyEqualTo(cam.X_CdT_transform(), 1e-3)
    k = cam.intrinsics
    for X in path:
        X_CT = (X @ X_PC).inverse() @ X_WT
        assert tag_in_view(X_CT, cam.K(), k.width, k.height, cam.tag_size_m, 40.0)


@pytest.fixture(scope="module")
def runs():
    return {
        name: simulate(load_scenario(SCENARIOS[name], ["record=false"]))
        for name in SCENARIOS
    }


def test_cogiro_e4_tca_recovers_within_limits(runs):
    """CoGiRo-class, 4 cm slack on C1/C2, τ_t = 100 N: both are slack after
    settling, TCA shortens them and they pass τ_t within a second, the servo
    converges and no tension reaches the 4 kN limit."""
    signals, outcome, h = runs["cogiro"]
    robot = h.models.true_robot
    assert outcome["status"] == "ok" and outcome["converged"]
    t, tau = signals["t"], signals["tension_measured"]
    tau_t = 100.0
    assert np.all(tau[0, [0, 1]] < tau_t)
    for c in (0, 1):
        above = np.flatnonzero(tau[:, c] >= tau_t)
        assert t[above[0]] < 1.0, f"C{c + 1}"
    assert np.any(signals["cable_velocity_tca"][:, :2] < 0.0)
    assert np.all(signals["cable_velocity_tca"] <= 0.0)
    assert signals["tension_true"].max() < robot.max_tension
    e = signals["features"][-1] - signals["features_desired"]
    assert np.linalg.norm(e) < 0.01


def test_cube_e4_runs_within_limits_and_its_pretension_absorbs_the_slack(runs):
    """Fully-constrained cube, 4 cm slack on C1/C2: the run converges with
    every tension in [τ_t, τ_max]. The slack never shows: the pretension of
    the static solution (the max-min LP of kinematics.static_tensions drives
    one cable of a fully-constrained robot to its tension limit) stretches
    the cables by 2-4 cm, so the platform takes up the slack by moving a
    little, C1/C2 stay taut and TCA has nothing to correct (see the README's
    tension-management section)."""
    signals, outcome, h = runs["fully_constrained_cube"]
    robot = h.models.true_robot
    assert outcome["status"] == "ok" and outcome["converged"]
    tau = signals["tension_true"]
    assert tau.max() <= robot.max_tension
    assert tau.min() >= 10.0  # τ_t: all eight taut throughout
    assert np.all(signals["n_taut"] == 8)
    np.testing.assert_array_equal(signals["cable_velocity_tca"], 0.0)
    e = signals["features"][-1] - signals["features_desired"]
    assert np.linalg.norm(e) < 0.01
