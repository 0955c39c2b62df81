"""The parts of Fig. 4, each into a fresh DiagramBuilder: the systems they
add under their Fig. 4 names, what they connect, and the ports they leave
for the caller."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from cdpr_drake.assembly.closed_loop import desired_features, initial_lengths
from cdpr_drake.assembly.parts import (
    FAULT_PLACES,
    add_cable_robot,
    add_camera,
    add_loggers,
    add_servo_loop,
    add_tension_management,
    camera_configs,
    export_outputs,
    insert_faults,
)
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.features import features_from_pose
from cdpr_drake.model.scenario import load_scenario, make_models
from cdpr_drake.systems.plant import CablePlant

FAULTS = (
    "faults=[{kind: sensor_stuck, cable: 1, value: 3.0},"
    " {kind: winch_stall, cable: 2},"
    " {kind: cable_break, cable: 3, t_start: 0.0},"
    " {kind: tag_occlusion, t_start: 0.0}]"
)


@pytest.fixture(scope="module")
def e4():
    scenario = load_scenario("E4", ["ideal=true", "record=false"])
    return scenario, make_models(scenario)


def names(builder):
    return {s.get_name() for s in builder.GetSystems()}


def pose_source(builder, X):
    return builder.AddSystem(ConstantValueSource(AbstractValue.Make(X)))


def test_insert_faults_adds_nothing_without_a_fault_of_its_place(e4):
    scenario, _ = e4
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.ones(8)))
    port = source.get_output_port()
    for place in FAULT_PLACES:
        ports, system = insert_faults(builder, place, scenario.faults, port)
        assert ports == (port,) and system is None
    assert len(builder.GetSystems()) == 1


def test_insert_faults_after_an_output_and_before_an_input(e4):
    scenario, _ = e4
    faults = load_scenario("E4", [FAULTS]).faults
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.full(8, 5.0)))
    (after,), sensor = insert_faults(
        builder, "sensor", faults, source.get_output_port()
    )
    assert sensor.get_name() == "SensorFaults"
    assert after == sensor.tension_measured_output
    plant = builder.AddSystem(CablePlant(e4[1].true_robot))
    (before,), cable = insert_faults(builder, "cable", faults, plant.cable_length_input)
    assert cable.get_name() == "CableBreak" and before == cable.cable_length_input
    assert builder.IsConnectedOrExported(plant.cable_length_input)


def test_add_cable_robot_leaves_the_command_and_the_readings(e4):
    scenario, models = e4
    robot = models.true_robot
    builder = DiagramBuilder()
    l0 = initial_lengths(scenario, robot)
    cdpr = add_cable_robot(builder, robot, l0, sensor_period=0.01, ideal=True)
    assert {"CablePlant", "Winches", "TensionSensors"} <= names(builder)
    assert cdpr.faults == {}
    assert (
        cdpr.cable_velocity_command_input == cdpr.winches.cable_velocity_command_input
    )
    assert cdpr.tension_measured_output == cdpr.sensors.tension_measured_output
    assert not builder.IsConnectedOrExported(cdpr.cable_velocity_command_input)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(robot.num_cables)))
    builder.Connect(zero.get_output_port(), cdpr.cable_velocity_command_input)
    export_outputs(builder, {"tension_measured": cdpr.tension_measured_output})
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = cdpr.plant.GetMyMutableContextFromRoot(
        simulator.get_mutable_context()
    )
    cdpr.plant.set_state(plant_context, scenario.initial_pose.to_rigid_transform())
    simulator.AdvanceTo(0.05)
    # The winches feed the plant: with zero command the lengths stay at l0.
    context = simulator.get_context()
    np.testing.assert_allclose(
        cdpr.winches.cable_length_output.Eval(
            cdpr.winches.GetMyContextFromRoot(context)
        ),
        l0,
    )
    # The sensors read the plant: E4's slack cables C1, C2 near 0, the rest
    # taut.
    tau = diagram.GetOutputPort("tension_measured").Eval(context)
    assert np.all(tau[:2] < 0.1) and np.all(tau[2:] > 1.0)


def test_add_cable_robot_with_faults_between_its_blocks(e4):
    scenario, models = e4
    faults = load_scenario("E4", [FAULTS]).faults
    builder = DiagramBuilder()
    l0 = initial_lengths(scenario, models.true_robot)
    cdpr = add_cable_robot(
        builder, models.true_robot, l0, sensor_period=0.01, faults=faults
    )
    assert set(cdpr.faults) == {"sensor", "winch", "cable"}
    assert cdpr.cable_velocity_command_input == (
        cdpr.faults["winch"].cable_velocity_command_input
    )
    assert cdpr.tension_measured_output == (
        cdpr.faults["sensor"].tension_measured_output
    )
    assert {"SensorFaults", "WinchFaults", "CableBreak"} <= names(builder)


def test_add_camera_sees_the_tag_at_the_initial_pose(e4):
    scenario, models = e4
    X_WP0 = scenario.initial_pose.to_rigid_transform()
    builder = DiagramBuilder()
    source = pose_source(builder, X_WP0)
    camera = add_camera(builder, scenario, models, source.get_output_port())
    assert camera.camera.get_name() == "Camera"
    assert camera.faults is None and camera.video is None
    features = camera.feature_extraction
    assert features.get_name() == "FeatureExtraction"
    export_outputs(builder, {"features": features.features_output})
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(scenario.control_period)  # past the first extraction
    s = diagram.GetOutputPort("features").Eval(simulator.get_context())
    true_camera, _ = camera_configs(scenario, models)
    X_CT = true_camera.X_PC_transform().inverse() @ X_WP0.inverse()
    X_CT = X_CT @ scenario.camera.X_WT_transform()
    expected, _, _ = features_from_pose(X_CT, scenario.camera.X_CdT_transform())
    # The true mount makes the image, the nominal mount reads it.
    np.testing.assert_allclose(s[3:5], expected[3:5], atol=1e-6)


def test_add_camera_inserts_the_camera_faults(e4):
    scenario = load_scenario("E4", ["ideal=true", FAULTS])
    models = make_models(scenario)
    builder = DiagramBuilder()
    source = pose_source(builder, scenario.initial_pose.to_rigid_transform())
    camera = add_camera(builder, scenario, models, source.get_output_port())
    assert camera.faults.get_name() == "CameraFaults"
    export_outputs(builder, {"visible": camera.feature_extraction.visible_output})
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(2 * scenario.control_period)
    # The tag is occluded from t = 0: never seen.
    assert diagram.GetOutputPort("visible").Eval(simulator.get_context())[0] == 0.0


def test_add_servo_loop_drives_the_cables_from_the_features(e4):
    scenario, models = e4
    builder = DiagramBuilder()
    source = pose_source(builder, scenario.initial_pose.to_rigid_transform())
    camera = add_camera(builder, scenario, models, source.get_output_port())
    servo = add_servo_loop(
        builder,
        scenario,
        models,
        camera.feature_extraction,
        s_desired=desired_features(scenario),
    )
    assert [s.get_name() for s in (servo.law, servo.adjoint, servo.jacobian)] == [
        "VisualServoLaw",
        "Adjoint",
        "CableJacobian",
    ]
    assert servo.estimator.get_name() == "PoseEstimator"
    assert servo.cable_velocity_output == servo.jacobian.cable_velocity_output
    export_outputs(
        builder,
        {
            "V_C_C": servo.law.V_C_C_output,
            "cable_velocity": servo.cable_velocity_output,
        },
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(scenario.control_period)
    context = simulator.get_context()
    V_C_C = diagram.GetOutputPort("V_C_C").Eval(context)
    assert np.linalg.norm(V_C_C) > 0  # far from s*: the law commands a twist
    assert np.linalg.norm(diagram.GetOutputPort("cable_velocity").Eval(context)) > 0


@pytest.mark.parametrize("mode", ["tca", "tda"])
def test_add_tension_management_adds_its_correction_to_the_command(e4, mode):
    scenario = load_scenario("E4", ["ideal=true", f"tension_management={mode}"])
    models = make_models(scenario)
    m = models.nominal_robot.num_cables
    builder = DiagramBuilder()
    tau = builder.AddSystem(ConstantVectorSource(np.full(m, 0.2)))  # all slack
    vs = builder.AddSystem(ConstantVectorSource(np.linspace(-0.01, 0.01, m)))
    X_WP_hat = pose_source(builder, scenario.initial_pose.to_rigid_transform())
    tension = add_tension_management(
        builder,
        scenario,
        models,
        tension_measured=tau.get_output_port(),
        X_WP_hat=X_WP_hat.get_output_port(),
        cable_velocity_vs=vs.get_output_port(),
    )
    assert (tension.tca is None) == (mode == "tda")
    assert (tension.tda is None) == (mode == "tca")
    assert tension.adder.get_name() == ("VS+TDA" if mode == "tda" else "VS+TCA")
    export_outputs(
        builder,
        {"command": tension.command_output, "correction": tension.correction_output},
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.1)
    context = simulator.get_context()
    correction = diagram.GetOutputPort("correction").Eval(context)
    assert np.all(correction < 0)  # slack cables are pulled in
    np.testing.assert_array_equal(
        diagram.GetOutputPort("command").Eval(context),
        np.linspace(-0.01, 0.01, m) + correction,
    )


def test_add_loggers_names_a_logger_per_port(e4):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.arange(3.0)))
    loggers = add_loggers(builder, {"a": source.get_output_port()}, 0.1)
    assert list(loggers) == ["a"] and loggers["a"].get_name() == "log_a"
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.3)
    log = loggers["a"].FindLog(simulator.get_context())
    np.testing.assert_array_equal(log.data()[:, -1], [0.0, 1.0, 2.0])


def test_add_servo_loop_refuses_a_law_without_a_twist_output(e4):
    scenario, models = e4
    builder = DiagramBuilder()
    source = pose_source(builder, scenario.initial_pose.to_rigid_transform())
    camera = add_camera(builder, scenario, models, source.get_output_port())
    with pytest.raises(ConfigError, match="law: expected .* 'V_C_C'"):
        add_servo_loop(
            builder,
            scenario,
            models,
            camera.feature_extraction,
            s_desired=desired_features(scenario),
            law=LeafSystem(),
        )
