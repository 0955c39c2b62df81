"""Scenarios: the built-in experiments, overrides, nominal vs truth, and bad
input refused with one line that names the field."""

from pathlib import Path

import numpy as np
import pytest

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import desired_tag_pose
from cdpr_drake.model.pose import DerivedPose
from cdpr_drake.model.scenario import (
    Scenario,
    builtin_scenarios,
    load_scenario,
    load_with_overrides,
    make_models,
)


def test_the_six_experiments_are_the_papers():
    assert {f"E{i}" for i in range(1, 7)} <= set(builtin_scenarios())
    expect = {
        "E1": (0.0, False),
        "E2": (0.0, True),
        "E3": (0.04, False),
        "E4": (0.04, True),
        "E5": (0.08, False),
        "E6": (0.08, True),
    }
    for name, (slack, tca) in expect.items():
        s = load_scenario(name)
        assert s.experiment == name
        assert s.slack_m == slack and s.tca.enabled == tca
        assert s.slack_cables == [1, 2]
        assert s.tca.tau_threshold_N == 1.0 and s.tca.k_c == 0.04
        assert s.control_rate_hz == 25.0 and s.tca.rate_hz == 25.0


def test_overrides_in_yaml_syntax():
    s = load_scenario(
        "E4",
        [
            "tca.k_c=0.02",
            "tca.enabled=false",
            "model_errors.cable_EA_scale=!Gaussian {mean: 1.0, stddev: 0.05}",
            "adaptive={gain_at_zero: 2.0, gain_at_infinity: 0.5, slope_at_zero: 10}",
            "camera.mode=rendered",
        ],
    )
    assert s.tca.k_c == 0.02 and not s.tca.enabled
    assert s.tca.rate_hz == 25.0  # untouched siblings keep their values
    assert s.adaptive.gain_at_zero == 2.0
    assert s.camera.mode == "rendered"
    assert s.slack_m == 0.04


def test_scenario_round_trips_through_yaml(tmp_path):
    s = load_scenario("E6", ["seed=7"])
    path = tmp_path / "s.yaml"
    path.write_text(s.to_yaml())
    again = load_scenario(str(path))
    assert again.to_yaml() == s.to_yaml()


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["tca.kc=1"], "scenario.tca.kc: unknown key"),
        (["tca.k_c=fast"], "scenario.tca.k_c: expected a number"),
        (["tca.k_c=-1"], "tca.k_c"),
        (["duration_s=0"], "duration_s"),
        (["duration_s=.nan"], "duration_s"),
        (["tca.rate_hz=1000"], "tca.rate_hz: expected 25 to 512"),
        (["slack_m=-0.01"], "slack_m"),
        (["camera.mode=fisheye"], "camera.mode"),
        (["lambda_gain=0"], "lambda_gain"),
        (["latency_s=0.5"], "latency_s"),
        (["initial_pose.xyz=[1, 2]"], "initial_pose"),
        (["slack_m"], "--set: expected key=value"),
        (["=3"], "--set"),
    ],
)
def test_bad_scenarios_are_refused_with_one_line(overrides, needle):
    with pytest.raises(ConfigError) as info:
        load_scenario("E4", overrides)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_experiment(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(str(tmp_path / "nope.yaml"))
    with pytest.raises(ConfigError, match="E1"):
        load_scenario("E9")


def test_models_ideal_and_perturbed():
    ideal = make_models(load_scenario("E4", ["ideal=true"]))
    assert ideal.true_robot is ideal.nominal_robot
    assert ideal.true_X_PC.IsExactlyEqualTo(ideal.nominal_X_PC)
    a = make_models(load_scenario("E4", ["seed=1"]))
    b = make_models(load_scenario("E4", ["seed=1"]))
    c = make_models(load_scenario("E4", ["seed=2"]))
    np.testing.assert_array_equal(a.true_robot.p_WA, b.true_robot.p_WA)
    assert not np.allclose(a.true_robot.p_WA, c.true_robot.p_WA)
    dA = a.true_robot.p_WA - a.nominal_robot.p_WA
    assert 0 < np.abs(dA).max() < 0.01  # millimetres, as the defaults say
    scale = a.true_robot.EA / a.nominal_robot.EA
    assert np.all((scale >= 0.9) & (scale <= 1.1))
    dX = a.nominal_X_PC.InvertAndCompose(a.true_X_PC)
    assert 0 < np.linalg.norm(dX.translation()) < 0.02


def test_default_scenario_validates():
    Scenario().validate()


# --- the goal from desired_pose ------------------------------------------------

# The goal E1-E6 had before it came from desired_pose: the same, rounded.
ROUNDED_X_CdT = (
    "{xyz: [-0.1393, 0.1149, 0.3502], rxyz_deg: [-178.791, -22.267, 148.710]}"
)


def _goal_of(scenario):
    c = scenario.camera
    return desired_tag_pose(
        scenario.desired_pose.to_rigid_transform(),
        c.X_PC_transform(),
        c.X_WT_transform(),
    )


def test_the_servo_goal_comes_from_desired_pose():
    """X_CdT = (X_WP* X_PC)⁻¹ X_WT with the nominal mount; for E4 it is the
    rounded pose the scenarios used to give, to 3.2e-5 m."""
    s = load_scenario("E4")
    assert s.goal_is_derived and isinstance(s.camera.X_CdT, DerivedPose)
    X_CdT = s.camera.X_CdT_transform()
    assert X_CdT.IsNearlyEqualTo(_goal_of(s), 1e-12)
    old = load_scenario("E4", [f"camera.X_CdT={ROUNDED_X_CdT}"])
    assert not old.goal_is_derived
    d = X_CdT.InvertAndCompose(old.camera.X_CdT_transform())
    assert 1e-5 < np.linalg.norm(d.translation()) < 3.2e-5


def test_validating_again_follows_a_new_desired_pose():
    s = load_scenario("E4")
    before = s.camera.X_CdT_transform()
    s.desired_pose.xyz = [-0.05, -0.15, 0.40]
    s.validate()
    assert not s.camera.X_CdT_transform().IsNearlyEqualTo(before, 1e-3)
    assert s.camera.X_CdT_transform().IsNearlyEqualTo(_goal_of(s), 1e-12)


def test_the_derived_goal_is_in_meta_but_not_in_the_yaml():
    s = load_scenario("E4")
    assert "X_CdT" not in s.to_yaml()
    assert s.to_dict()["camera"]["X_CdT"]["xyz"] == s.camera.X_CdT.xyz


def test_camera_X_CdT_alone_overrides_and_sets_desired_pose():
    s = load_scenario("E4", [f"camera.X_CdT={ROUNDED_X_CdT}"])
    c = s.camera
    X_WPd = c.X_WT_transform() @ c.X_CdT_transform().inverse()
    X_WPd = X_WPd @ c.X_PC_transform().inverse()
    assert s.desired_pose.to_rigid_transform().IsNearlyEqualTo(X_WPd, 1e-12)
    np.testing.assert_allclose(s.desired_pose.xyz, [-0.11, -0.20, 0.366], atol=1e-4)


@pytest.mark.parametrize(
    "overrides, ok",
    [
        # desired_pose 85 mm from the pose whose goal X_CdT is.
        (["desired_pose.xyz=[-0.05, -0.15, 0.40]"], False),
        # The paper's desired pose, which the rounded goal is 0.03 mm from.
        (["desired_pose.xyz=[-0.11, -0.20, 0.366]"], True),
    ],
)
def test_desired_pose_and_camera_X_CdT_must_agree(overrides, ok):
    overrides = overrides + [f"camera.X_CdT={ROUNDED_X_CdT}"]
    if ok:
        load_scenario("E4", overrides)
        return
    with pytest.raises(ConfigError) as info:
        load_scenario("E4", overrides)
    message = str(info.value)
    assert message.startswith("camera.X_CdT: 85.") and "mm and" in message
    assert "\n" not in message


def test_a_desired_pose_with_the_tag_out_of_view_is_refused():
    with pytest.raises(ConfigError, match="desired_pose: the tag is outside"):
        load_scenario("E4", ["desired_pose.xyz=[0.4, 0.4, 0.3]"])


# --- what the file sets ----------------------------------------------------------


def test_a_relative_robot_path_is_taken_from_the_scenario_file(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "my_robot.yaml").write_text(
        (Path(__file__).parents[2] / "cdpr_drake/robots/acrobot.yaml").read_text()
    )
    (folder / "run.yaml").write_text("robot: my_robot.yaml\nduration_s: 1.0\n")
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    s = load_scenario("study/run.yaml")
    assert Path(s.robot) == Path("study/my_robot.yaml")
    # On the command line a path is the user's, from the working directory.
    s = load_scenario("study/run.yaml", ["robot=study/my_robot.yaml"])
    assert s.robot == "study/my_robot.yaml"


def test_a_scenario_without_initial_pose_takes_the_robot_s():
    s = load_with_overrides(Scenario, "E4", ["robot=cogiro"])
    assert (s.initial_pose.xyz, s.initial_pose.rxyz_deg) == (
        [1.0, 0.6, 1.8],
        [-8.0, 5.0, 4.0],
    )
    # A field of it set alone goes over the robot's.
    s = load_with_overrides(
        Scenario, "E4", ["robot=cogiro", "initial_pose.xyz=[0, 0, 2]"]
    )
    assert (s.initial_pose.xyz, s.initial_pose.rxyz_deg) == (
        [0, 0, 2],
        [-8.0, 5.0, 4.0],
    )
    # A scenario that sets one keeps it.
    s = load_with_overrides(Scenario, "cogiro_E4", ["robot=acrobot"])
    assert s.initial_pose.xyz == [1.0, 0.6, 1.8]
