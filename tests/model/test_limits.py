"""The bounds of what the simulator can run (model/limits.py): the cable
modes against independent computations (the quadratic formula of one cable
on a point mass; a finite difference of the cables' wrench), the robot
refusals they give, the weight check, the inertia warning, names that are
not paths."""

import dataclasses
import math

import numpy as np
import pytest

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model import limits
from cdpr_drake.model.caspr import CASPR_PREFIX
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg
from cdpr_drake.model.robot import (
    Robot,
    load_robot,
    load_robot_config,
    reference_pose,
)

CASPR_ACROBOT = "tests/data/caspr/ACROBOT"


def _one_cable(EA, c, mass=2.0, length=1.0):
    """A point-like platform under one vertical cable anchored at its centre
    of mass (no lever arm: the rotation is free)."""
    config = dataclasses.replace(
        load_robot_config("acrobot"),
        exit_points_W=[[0.0, 0.0, 1.0 + length]],
        anchor_points_P=[[0.0, 0.0, 0.0]],
        mass_kg=mass,
        cable_EA_N=[EA],
        cable_damping_Ns_per_m=[c],
        max_tension_N=1e3,
        initial_pose=None,
        plant_demo=None,
        pulleys=[],
    )
    return Robot.from_config(config)


@pytest.mark.parametrize("EA, c", [(5e3, 20.0), (5e3, 0.0), (50.0, 400.0)])
def test_one_cable_on_a_point_mass_is_the_quadratic_formula(EA, c):
    robot = _one_cable(EA, c)
    R, p = np.eye(3), np.array([0.0, 0.0, 1.0])
    m, k = robot.mass, EA / 1.0
    # m s² + c s + k = 0.
    roots = np.roots([m, c, k])
    assert limits.cable_mode_rate(robot, R, p) == pytest.approx(np.abs(roots).max())
    assert limits.cable_mode_rate(robot, R, p, "stiffness") == pytest.approx(
        math.sqrt(k / m)
    )
    assert limits.cable_mode_rate(robot, R, p, "damping") == pytest.approx(c / m)


def _wrench_about_com(robot, R_WP, p_WP, l0):
    """The cables' wrench [torque; force] about the centre of mass, with the
    plant's law τ = EA (d − l0) / l0 where taut."""
    p_PB = robot.p_PB @ R_WP.T
    d_vec = robot.p_WA - (p_WP + p_PB)  # from B to A: the pull
    d = np.linalg.norm(d_vec, axis=1)
    tau = robot.EA * (d - l0) / l0  # linear on both sides: the taut law
    f = (tau / d)[:, None] * d_vec
    r = p_PB - R_WP @ robot.p_PScm
    return np.concatenate([np.cross(r, f).sum(axis=0), f.sum(axis=0)])


def test_the_stiffness_is_a_finite_difference_of_the_cables_wrench():
    """At lengths just taut (τ = 0, so no geometric stiffness), K = −∂w/∂q
    by central differences of the wrench, q a small rotation about the centre
    of mass and a translation; the fastest undamped mode is the largest
    sqrt(eig(M⁻¹ K))."""
    robot = load_robot("acrobot")
    X = reference_pose(robot)
    R0, p0 = X.rotation().matrix(), X.translation()
    l0 = np.linalg.norm(robot.p_WA - (p0 + robot.p_PB @ R0.T), axis=1)
    com0 = p0 + R0 @ robot.p_PScm
    h = 1e-7
    K = np.zeros((6, 6))
    for j in range(6):
        w = []
        for sign in (1.0, -1.0):
            q = np.zeros(6)
            q[j] = sign * h
            theta = np.linalg.norm(q[:3])
            axis = q[:3] / theta if theta else np.array([1.0, 0.0, 0.0])
            C = np.array(
                [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
            )
            dR = np.eye(3) + math.sin(theta) * C + (1 - math.cos(theta)) * C @ C
            R = dR @ R0
            # The centre of mass moves by q[3:], the rotation is about it.
            p = com0 + q[3:] - R @ robot.p_PScm
            w.append(_wrench_about_com(robot, R, p, l0))
        K[:, j] = -(w[0] - w[1]) / (2 * h)
    M = np.zeros((6, 6))
    M[:3, :3] = R0 @ robot.I_Scm_P @ R0.T
    M[3:, 3:] = robot.mass * np.eye(3)
    expected = math.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real.max())
    rate = limits.cable_mode_rate(robot, R0, p0, "stiffness")
    assert rate == pytest.approx(expected, rel=1e-4)
    assert 100 < rate < 200  # ACROBOT: near its design's 100 rad/s


@pytest.mark.parametrize(
    "fields, needle",
    [
        (dict(cable_damping_Ns_per_m=[1e12]), "robot.cable_damping_Ns_per_m: the"),
        (dict(cable_EA_N=[1e12]), "robot.cable_EA_N: the platform's fastest"),
        (dict(mass_kg=1e-9), "mass 1e-09 kg"),
        (
            dict(inertia_P_about_com=(np.eye(3) * 1e-15).tolist()),
            "robot.inertia_P_about_com: the platform's fastest cable mode",
        ),
        (dict(max_tension_N=1e-6), "robot.max_tension_N: 8 cable(s) of at most"),
        (dict(mass_kg=1e9), "cannot hold the platform's weight"),
        (dict(winch=dict(time_constant_s=1e-9)), "robot.winch.time_constant_s"),
    ],
)
def test_what_the_integrator_cannot_take_is_refused(fields, needle):
    config = load_robot_config("acrobot")
    if "winch" in fields:
        fields = {"winch": dataclasses.replace(config.winch, **fields["winch"])}
    with pytest.raises(ConfigError) as info:
        Robot.from_config(dataclasses.replace(config, **fields))
    message = str(info.value)
    assert needle in message and "\n" not in message
    assert "expected" in message


def test_the_built_in_robots_are_well_within_the_bounds():
    for name in ("acrobot", "cogiro", "fully_constrained_cube"):
        robot = load_robot(name)
        X = reference_pose(robot)
        rate = limits.cable_mode_rate(robot, X.rotation().matrix(), X.translation())
        assert rate < limits.MAX_MODE_RATE_PER_S / 20, name


def test_a_placeholder_inertia_is_a_warning_once(capsys):
    """CASPR's ACROBOT carries 1 kg m² on a 1 kg, 0.3 m platform: up to 96
    times a box's moment. The robot loads; one warning line, once. CASPR's
    CAROCA (within 8 times) loads without one."""
    limits._warned.clear()
    spec = CASPR_PREFIX + CASPR_ACROBOT
    load_robot(spec)
    load_robot(spec)
    lines = [
        line
        for line in capsys.readouterr().err.splitlines()
        if "inertia_P_about_com" in line
    ]
    assert len(lines) == 1
    assert lines[0].startswith("cdpr-drake: warning: robot.inertia_P_about_com:")
    assert "times off a solid box of 1 kg" in lines[0]
    # ACROBOT's own file has the box's inertia: no warning.
    assert limits.inertia_plausibility(load_robot("acrobot"), "robot") is None
    caroca = load_robot(CASPR_PREFIX + "tests/data/caspr/CAROCA")
    assert limits.inertia_plausibility(caroca, "robot") is None


def test_the_inertia_box_falls_back_to_the_platform_size():
    """Every anchor at one point (a cable cam): the box is platform_size_m."""
    robot = load_robot("acrobot")
    config = dataclasses.replace(
        robot.config,
        anchor_points_P=[[0.0, 0.0, 0.0]] * 8,
        inertia_P_about_com=(np.eye(3) * 100.0).tolist(),
        initial_pose=None,
        plant_demo=None,
    )
    cam = Robot.from_config(config)
    warning = limits.inertia_plausibility(cam, "robot")
    assert warning is not None and "0.18 × 0.17 × 0.07 m" in warning


@pytest.mark.parametrize("name", ["E4", "my run", "E4-v2.1", "тест"])
def test_a_plain_name_passes(name):
    assert limits.plain_name(name, "experiment") == name


@pytest.mark.parametrize(
    "name", ["../E4", "a/b", "/tmp/x", "a\\b", "..", ".", "", "  ", "x\0y", None, 4]
)
def test_a_name_that_is_a_path_is_refused(name):
    with pytest.raises(ConfigError, match="^experiment: expected a name"):
        limits.plain_name(name, "experiment")


def test_the_scenario_checks_the_modes_at_its_own_start():
    """A start where cable 1 is a micrometre long: EA/l beyond reach there,
    though not at the robot's own initial_pose."""
    from cdpr_drake.model.scenario import load_scenario

    robot = load_robot("acrobot")
    p = robot.p_WA[0] - robot.p_PB[0] - [0.0, 0.0, 1e-6]
    with pytest.raises(ConfigError, match="at the scenario's initial_pose"):
        load_scenario(
            "E4", [f"initial_pose={{xyz: {p.tolist()}, rxyz_deg: [0, 0, 0]}}"]
        )
    X = pose_from_xyz_rxyz_deg(p, [0, 0, 0])
    assert limits.cable_mode_rate(robot, X.rotation().matrix(), X.translation()) > 1e4
