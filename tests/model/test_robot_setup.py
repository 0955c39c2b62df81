"""The rule that gives any robot a camera, a tag, a goal and an E4-like
experiment (model/robot_setup.py), on the CASPR fixtures."""

import shutil
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import tag_in_view
from cdpr_drake.model.kinematics import cable_lengths
from cdpr_drake.model.robot import load_robot
from cdpr_drake.model.robot_setup import (
    SetupRule,
    camera_for,
    e4_like_scenario,
    frame_size,
    goal_for,
    initial_pose,
    tau_threshold,
)
from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.model.workspace import is_static_feasible, straight_path

DATA = Path(__file__).parents[1] / "data" / "caspr"
COGIRO_DIR = DATA / "CoGiRo"
COGIRO = f"caspr:{COGIRO_DIR}"
ACROBOT = f"caspr:{DATA / 'ACROBOT'}"


def test_camera_under_the_platform_looking_down_at_the_tag_below():
    robot = load_robot(COGIRO)
    X0 = initial_pose(robot)
    camera = camera_for(robot, X0, SetupRule())
    X_PC = camera.X_PC_transform()
    # Under the middle of the anchors' box, at its lowest face.
    lo, hi = robot.p_PB.min(axis=0), robot.p_PB.max(axis=0)
    np.testing.assert_allclose(
        X_PC.translation(), [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
    )
    # Optical axis +Cz along −Wz.
    X_WC = X0 @ X_PC
    np.testing.assert_allclose(X_WC.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-15)
    # The tag on the floor straight under the camera, face up, 0.2 × height.
    X_WT = camera.X_WT_transform()
    np.testing.assert_allclose(X_WT.translation()[:2], X_WC.translation()[:2])
    assert X_WT.translation()[2] == 0.0
    assert X_WT.rotation().IsExactlyEqualTo(RotationMatrix())
    assert camera.tag_size_m == round(0.2 * X_WC.translation()[2], 3)
    # So it is 80 px wide at the start, an eighth of the image.
    k = camera.intrinsics
    assert k.fx * camera.tag_size_m / X_WC.translation()[2] == pytest.approx(80, 0.01)
    assert camera.X_CdT is None


def test_goal_is_the_first_feasible_diagonal_move_in_view():
    rule = SetupRule()
    robot = load_robot(COGIRO)
    X0 = initial_pose(robot)
    camera = camera_for(robot, X0, rule)
    tau_t = tau_threshold(robot, rule, force_min_N=100.0)
    assert tau_t == 100.0  # CASPR's force_min, above 3 % of the weight (27 N)
    X1 = goal_for(robot, X0, camera, tau_t, rule)
    # A tenth of the frame and a 10° turn, halved here once: the full move's
    # end would leave the tag outside the image of a camera 2 m above it.
    step = np.linalg.norm((X1.translation() - X0.translation())[:2])
    assert step == pytest.approx(0.1 * frame_size(robot) / 2)
    assert X1.translation()[2] == X0.translation()[2]
    yaw = RotationMatrix(X0.rotation().inverse() @ X1.rotation()).ToAngleAxis()
    assert np.degrees(yaw.angle()) == pytest.approx(10.0 / 2)
    np.testing.assert_allclose(yaw.axis(), [0, 0, 1], atol=1e-12)
    K, k = camera.K(), camera.intrinsics
    X_PC, X_WT = camera.X_PC_transform(), camera.X_WT_transform()
    for X in straight_path(X0, X1, 21):
        assert is_static_feasible(robot, X, tau_lb=tau_t)
        X_CT = (X @ X_PC).inverse() @ X_WT
        assert tag_in_view(X_CT, K, k.width, k.height, camera.tag_size_m, 40.0)


def test_goal_full_move_and_refusal():
    """ACROBOT's CASPR model: the full move at a low τ_t; a τ_t near the
    cables' limit, which no tensions at the initial pose reach, refused."""
    rule = SetupRule()
    robot = load_robot(ACROBOT)
    X0 = initial_pose(robot)
    camera = camera_for(robot, X0, rule)
    full = goal_for(robot, X0, camera, 0.3, rule)
    full_step = np.linalg.norm(full.translation() - X0.translation())
    assert full_step == pytest.approx(0.1 * frame_size(robot))
    with pytest.raises(ConfigError, match="cannot hold its initial pose"):
        goal_for(robot, X0, camera, 0.9 * robot.max_tension, rule)


def test_a_robot_without_an_initial_pose_is_refused():
    robot = load_robot("cogiro").with_changes(initial_pose=None)
    with pytest.raises(ConfigError, match=r"^robot.initial_pose: cogiro gives none"):
        initial_pose(robot)


def test_a_camera_under_the_floor_is_refused():
    robot = load_robot(COGIRO)
    with pytest.raises(ConfigError, match="under the floor"):
        camera_for(robot, RigidTransform([0.0, 0.0, -1.0]), SetupRule())


def test_e4_like_scenario_numbers_by_the_rule():
    scenario = e4_like_scenario(COGIRO, force_min_N=100.0)
    robot = load_robot(COGIRO)
    X0 = initial_pose(robot)
    weight = robot.mass * 9.81
    assert scenario.robot == COGIRO
    assert scenario.initial_pose.xyz == [0.0, 0.0, 2.0]
    assert scenario.tca.enabled and scenario.tca.tau_threshold_N == 100.0
    # One TCA period at k_c τ_t past taut adds max(m g / 4, τ_t) to a cable
    # of the mean stiffness.
    k_mean = np.mean(robot.EA / cable_lengths(robot, X0))
    v_c = scenario.tca.k_c * scenario.tca.tau_threshold_N
    assert k_mean * v_c * 0.04 == pytest.approx(max(weight / 4, 100.0))
    # The slack is wound in in one second.
    assert scenario.slack_cables == [1, 2]
    assert scenario.slack_m == pytest.approx(v_c, rel=5e-3)  # 3 digits
    assert scenario.pretension == "tda" and scenario.pretension_min_N == 100.0
    assert scenario.tda.tau_ref_N == pytest.approx(100.0 + weight / 8)
    assert scenario.end.max_speed_m_per_s == pytest.approx(frame_size(robot) / 1.2)
    # The goal drives the servo: X_CdT from desired_pose, camera and tag.
    cam = scenario.camera
    X_CdT = (
        scenario.desired_pose.to_rigid_transform() @ cam.X_PC_transform()
    ).inverse() @ cam.X_WT_transform()
    assert X_CdT.IsNearlyEqualTo(cam.X_CdT_transform(), 1e-9)


def test_on_the_default_robot_the_rule_gives_about_e4s_numbers():
    """ACROBOT: τ_t near the paper's 1 N, k_c τ_t near E4's 0.04 m/s and a
    slack near E4's 4 cm: the rule is E4's choices, written for any robot."""
    scenario = e4_like_scenario("acrobot")
    tau_t = scenario.tca.tau_threshold_N
    assert tau_t == pytest.approx(1.0, abs=0.05)
    assert scenario.tca.k_c * tau_t == pytest.approx(0.04, rel=0.25)
    assert scenario.slack_m == pytest.approx(0.04, rel=0.25)


def test_caspr_robot_in_a_scenario_file_relative_to_the_file(tmp_path, monkeypatch):
    """`robot: caspr:CoGiRo` in a scenario file names the folder beside the
    file, wherever the program runs."""
    shutil.copytree(COGIRO_DIR, tmp_path / "robots" / "CoGiRo")
    text = e4_like_scenario(f"caspr:{COGIRO_DIR}", force_min_N=100.0).to_yaml()
    assert f"robot: caspr:{COGIRO_DIR}\n" in text
    scenario_file = tmp_path / "robots" / "cogiro_e4.yaml"
    scenario_file.write_text(text.replace(f"caspr:{COGIRO_DIR}", "caspr:CoGiRo"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scenario = load_scenario(str(scenario_file))
    assert scenario.robot == f"caspr:{tmp_path / 'robots' / 'CoGiRo'}"
    assert load_robot(scenario.robot).name == "CoGiRo"
