"""Robots of 1, 3, 4 and 6 cables in motion: the CablePlant held against an
independent integration (scipy's solve_ivp on Newton-Euler equations of the
centre of mass written here), the plant demo on each, and the six-cable
RoboCrane-type robot's closed loop converging."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from cdpr_drake.assembly.plant_demo import (
    PlantDemoConfig,
    initial_pose,
    length_profile,
    load_plant_demo_config,
)
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.statics import GEOMETRICO_STATIC, MAXMIN, hold_platform
from cdpr_drake.simulation.closed_loop import simulate
from cdpr_drake.simulation.plant_demo import run, simulate_plant_only
from cdpr_drake.simulation.run_dir import read_run

ROBOTS = Path(__file__).parents[1] / "data" / "robots"
NAMES = ["one_cable", "three_cables", "cable_cam", "robocrane"]
TIGHT = SimulatorConfig(
    integration_scheme="runge_kutta5", accuracy=1e-10, max_step_size=0.005
)


def _robot(name):
    return load_robot(str(ROBOTS / f"{name}.yaml"))


def _reference_rhs(robot, profile):
    """Newton-Euler of the centre of mass, attitude as a rotation matrix
    (9 numbers, re-orthonormalised where used), ω in W: a formulation of
    its own, sharing only the cable law τ = max(0, (EA/l)(d − l) + c ḋ)."""
    I_P, g = robot.I_Scm_P, np.array([0.0, 0.0, -9.81])

    def rhs(t, y):
        p_cm, R, v_cm, w = y[0:3], y[3:12].reshape(3, 3), y[12:15], y[15:18]
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        r = (robot.p_PB - robot.p_PScm) @ R.T
        ab = p_cm + r - robot.p_WA
        d = np.linalg.norm(ab, axis=1)
        u = ab / d[:, None]
        ddot = np.sum(u * (v_cm + np.cross(w, r)), axis=1)
        l = profile(t)
        tau = robot.EA / l * (d - l) + robot.damping * ddot
        tau = np.where((d > l) & (tau > 0.0), tau, 0.0)
        f = -tau[:, None] * u
        I_W = R @ I_P @ R.T
        torque = np.sum(np.cross(r, f), axis=0)
        dw = np.linalg.solve(I_W, torque - np.cross(w, I_W @ w))
        W_hat = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        a = f.sum(axis=0) / robot.mass + g
        return np.concatenate([v_cm, (W_hat @ R).ravel(), a, dw])

    return rhs


@pytest.mark.parametrize("name", NAMES)
def test_plant_agrees_with_solve_ivp_on_few_cables(name):
    """1 s of the robot's demo profile from its start (the first pair paid
    out from 0.5 s): the plant's pose against DOP853 at tight tolerance, to
    1e-8 m and 1e-8 rad (both agree to about 1e-11)."""
    robot = _robot(name)
    start = hold_platform(robot, initial_pose(robot))
    profile = length_profile(robot, start, None)
    T = 1.0
    times = np.linspace(0.2, T, 5)
    R0 = start.X_WP.rotation().matrix()
    y = np.concatenate(
        [start.X_WP.translation() + R0 @ robot.p_PScm, R0.ravel(), np.zeros(6)]
    )
    rhs = _reference_rhs(robot, profile)
    ref, t0 = {}, 0.0
    for t1 in [k for k in profile.t if 0 < k < T] + [T]:  # kinks at the knots
        sol = solve_ivp(
            rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True
        )
        for t in times[(times > t0 - 1e-12) & (times <= t1 + 1e-12)]:
            ref[round(t, 9)] = sol.sol(t)
        y, t0 = sol.y[:, -1], t1
    moved = 0.0
    simulator, plant = simulate_plant_only(robot, profile, 0.0, TIGHT, start.X_WP)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    for t in times:
        simulator.AdvanceTo(t)
        X = plant.X_WP_output.Eval(context)
        yr = ref[round(t, 9)]
        U, _, Vt = np.linalg.svd(yr[3:12].reshape(3, 3))
        R_ref = U @ Vt
        p_ref = yr[0:3] - R_ref @ robot.p_PScm
        error = np.linalg.norm(X.translation() - p_ref)
        angle = Rotation.from_matrix(R_ref.T @ X.rotation().matrix()).magnitude()
        assert error < 1e-8 and angle < 1e-8, t
        moved = max(moved, np.linalg.norm(p_ref - start.X_WP.translation()))
    assert moved > 1e-3  # the test has motion to compare


@pytest.mark.parametrize(
    "name, method", [("one_cable", GEOMETRICO_STATIC), ("robocrane", MAXMIN)]
)
def test_plant_demo_runs_on_few_cables(tmp_path, name, method):
    """The plant demo on a robot file of its own: it starts at rest where
    the statics put it, pays out its first pair and ends "ok"."""
    robot = _robot(name)
    config = PlantDemoConfig(
        robot=str(ROBOTS / f"{name}.yaml"), duration_s=2.0, record=False
    )
    config = load_plant_demo_config(config, robot)
    run(config, tmp_path / name)
    meta, s = read_run(tmp_path / name)
    assert meta["status"] == "ok" and meta["start"]["method"] == method
    assert s["cable_length"].shape[1] == robot.num_cables
    early = s["t"] < 0.5
    assert np.ptp(s["p_WP"][early], axis=0).max() < 1e-9  # at rest
    assert np.ptp(s["p_WP"], axis=0).max() > 1e-3  # then it moves


def test_robocrane_closed_loop_converges():
    """Six cables (A square), two per exit point: 2.5D VS with the ideal
    model ends within a few millimetres of desired_pose, every cable taut
    and Π > 0 all along. Its robot file is named relative to the scenario."""
    scenario = load_scenario(
        str(ROBOTS / "robocrane_servo.yaml"), ["ideal=true", "record=false"]
    )
    assert scenario.robot == str(ROBOTS / "robocrane.yaml")
    signals, outcome, _ = simulate(scenario)
    assert outcome["status"] == "ok" and outcome["converged"]
    goal = np.array(scenario.desired_pose.xyz)
    assert np.linalg.norm(signals["p_WP"][-1] - goal) < 3e-3
    assert np.all(signals["n_taut"] == 6)
    assert np.all(signals["stability_min_eig"] > 0.0)
