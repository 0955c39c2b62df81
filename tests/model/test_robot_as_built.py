"""The robot as built in the robot file and the scenario: the per-cable
fields and their checks, the controller's nominal model, meta.json's robot
block, `--set robot.FIELD=VALUE`, the model errors of the drums and the
camera, and the true robot homed at the initial pose."""

import numpy as np
import pytest

from cdpr_drake import cli
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.cables import end_forces
from cdpr_drake.model.kinematics import static_tensions, unstretched_lengths
from cdpr_drake.model.robot import PulleyConfig, load_robot
from cdpr_drake.model.scenario import load_scenario, make_models, scenario_robot
from cdpr_drake.simulation.metrics import robot_from_meta

ACROBOT = load_robot()
BUILT = dict(
    pulley_radius_m=[0.015],
    pulley_axis_W=[[0.0, 0.0, 2.0]],
    cable_mass_per_length_kg_per_m=[0.0025],
    drum_scale=[1.001],
    length_offset_m=[-0.002],
)
OVERRIDES = [
    "robot.pulley_radius_m=[0.015]",
    "robot.pulley_axis_W=[[0, 0, 1]]",
    "robot.cable_mass_per_length_kg_per_m=[0.0025]",
]


def test_the_fields_one_for_all_or_per_cable():
    robot = ACROBOT.with_changes(**BUILT)
    m = robot.num_cables
    assert robot.pulley_radius.tolist() == [0.015] * m
    np.testing.assert_array_equal(robot.pulley_axis_W, np.tile([0, 0, 1.0], (m, 1)))
    np.testing.assert_array_equal(robot.p_WF, robot.p_WA)  # by default
    assert robot.drum_scale.tolist() == [1.001] * m
    assert robot.length_offset.tolist() == [-0.002] * m
    assert not robot.is_ideal and robot.has_pulleys and robot.has_sag
    assert ACROBOT.is_ideal and not ACROBOT.has_pulleys


@pytest.mark.parametrize(
    "changes, field",
    [
        (dict(pulley_radius_m=[-0.01]), "robot.pulley_radius_m"),
        (dict(pulley_radius_m=[0.01, 0.02]), "robot.pulley_radius_m"),
        (dict(pulley_radius_m=[0.01]), "robot.pulley_axis_W"),
        (dict(pulley_axis_W=[[0.0, 0.0, 0.0]]), "robot.pulley_axis_W"),
        (
            dict(pulley_fixed_point_W=[[0.0, 0.0, 1.0]] * 3),
            "robot.pulley_fixed_point_W",
        ),
        (dict(cable_mass_per_length_kg_per_m=[-1.0]), "robot.cable_mass_per_length"),
        (dict(drum_scale=[0.0]), "robot.drum_scale"),
        (dict(length_offset_m=[float("nan")]), "robot.length_offset_m"),
        (
            dict(pulley_radius_m=[0.01], pulleys=[PulleyConfig(cable=1)]),
            "robot.pulleys",
        ),
    ],
)
def test_bad_fields_are_refused_naming_them(changes, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        ACROBOT.with_changes(**changes)


def test_the_nominal_model_drops_the_robot_as_built():
    fixed = (ACROBOT.p_WA + [0.0, 0.0, 0.01]).tolist()
    robot = ACROBOT.with_changes(pulley_fixed_point_W=fixed, **BUILT)
    nominal = robot.nominal()
    assert nominal.is_ideal
    # A point pulley at pulley_fixed_point_W, drums exact, massless cables.
    np.testing.assert_array_equal(nominal.p_WA, np.array(fixed))
    np.testing.assert_array_equal(nominal.EA, robot.EA)
    assert ACROBOT.nominal() is ACROBOT


def test_meta_gains_the_fields_in_use_and_reads_them_back():
    assert "pulley_radius_m" not in ACROBOT.to_meta()
    robot = ACROBOT.with_changes(**BUILT)
    meta = robot.to_meta()
    for name in BUILT:
        assert name in meta
    back = robot_from_meta(meta)
    np.testing.assert_array_equal(back.pulley_radius, robot.pulley_radius)
    np.testing.assert_array_equal(back.length_offset, robot.length_offset)
    assert back.tension_sensor.location == "anchor"
    # The platform's box too (the room's checks and replays read it).
    cogiro = load_robot("cogiro")
    np.testing.assert_array_equal(
        robot_from_meta(cogiro.to_meta()).platform_size, [1.0, 0.95, 0.8]
    )


def test_set_robot_field_on_the_command_line_goes_to_robot_overrides():
    scenario = load_scenario("E1", OVERRIDES)
    assert scenario.robot_overrides == [o[len("robot.") :] for o in OVERRIDES]
    assert scenario.robot == "acrobot"
    robot = scenario_robot(scenario)
    assert robot.has_pulleys and robot.has_sag
    with pytest.raises(ConfigError, match=r"robot\.pulley_radius_m"):
        load_scenario("E1", ["robot.pulley_radius_m=[-1]"])


def test_bad_robot_field_exits_2_naming_it(tmp_path, capsys):
    argv = ["run", "E1", "--out", str(tmp_path / "E1"), "--no-record"]
    assert cli.main([*argv, "--set", "robot.drum_scale=[-1]"]) == 2
    assert "robot.drum_scale" in capsys.readouterr().err


def test_models_of_a_robot_as_built():
    scenario = load_scenario(
        "E1",
        OVERRIDES
        + [
            "model_errors.drum_scale_error=!Uniform {min: -0.002, max: 0.002}",
            "model_errors.length_offset_error_m=!Gaussian {mean: 0, stddev: 0.001}",
        ],
    )
    models = make_models(scenario)
    plain = make_models(load_scenario("E1"))
    true, nominal = models.true_robot, models.nominal_robot
    assert nominal.is_ideal and not true.is_ideal
    # The old errors drawn as before: the same samples as E1's.
    for key in (
        "exit_point_error_m",
        "cable_EA_scale",
        "camera_mount_rotation_error_rad",
    ):
        np.testing.assert_array_equal(models.samples[key], plain.samples[key])
    np.testing.assert_array_equal(nominal.p_WA, plain.nominal_robot.p_WA)
    # The pulleys move with their exit points' errors.
    np.testing.assert_allclose(true.p_WF, true.p_WA)
    np.testing.assert_allclose(
        true.p_WA - nominal.p_WA, models.samples["exit_point_error_m"]
    )
    drum = models.samples["drum_scale_error"]
    assert np.all(np.abs(drum) <= 0.002) and np.any(drum != 0)
    np.testing.assert_allclose(true.drum_scale, 1.0 + drum)


def test_the_true_robot_is_homed_at_the_initial_pose():
    """The winches count what the paper's model gives for the pretension
    (initial_lengths); the true drums' offsets make the platform hold those
    tensions there, but for the zero-offset errors."""
    scenario = load_scenario("E1", OVERRIDES)
    true = make_models(scenario).true_robot
    X0 = scenario.initial_pose.to_rigid_transform()
    tau = static_tensions(true, X0, tau_min=scenario.pretension_min_N)
    counts = unstretched_lengths(true, X0, tau)
    l_true = true.drum_scale * counts + true.length_offset
    _, tau_B, _ = end_forces(true, X0, l_true)
    np.testing.assert_allclose(tau_B, tau, rtol=1e-7)
    # The pulleys' arcs: a few centimetres of cable the point model misses.
    assert np.all(true.length_offset > 0.01)


def test_the_default_scenarios_keep_the_paper_robot():
    models = make_models(load_scenario("E4"))
    assert models.true_robot.is_ideal and models.true_camera_lens is None
    assert "drum_scale_error" not in models.samples


def test_camera_lens_errors_are_drawn():
    scenario = load_scenario(
        "E1",
        [
            "model_errors.focal_length_error=!Gaussian {mean: 0, stddev: 0.01}",
            "model_errors.distortion_k1=-0.1",
            "model_errors.image_latency_jitter_s=0.004",
        ],
    )
    models = make_models(scenario)
    lens = models.true_camera_lens
    assert lens is not None and lens.latency_jitter_s == 0.004
    assert lens.distortion.tolist() == [-0.1, 0.0, 0.0, 0.0]
    assert np.all(lens.focal_scale != 1.0)
    with pytest.raises(ConfigError, match="image_latency_jitter_s"):
        load_scenario("E1", ["model_errors.image_latency_jitter_s=-1"])
