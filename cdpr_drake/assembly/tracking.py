"""TODO."""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder

from cdpr_drake.assembly.closed_loop import (
    desired_features,
    initial_lengths,
)
from cdpr_drake.model.camera import (
    pose_config,
)
from cdpr_drake.model.scenario import Models, make_models
from cdpr_drake.model.tracking import Track, TrackingScenario
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
)
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.stability import StabilityMonitor
from cdpr_drake.systems.streamlog import StreamLogger
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tracking import KnownTagCorrection, MobileRobot, TwoTagCamera
from cdpr_drake.systems.winches import Winches, add_cable_length_feed


@dataclasses.dataclass
class TrackingHandles:
    """The systems that callers of make_tracking_diagram read."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    robot: MobileRobot
    camera: TwoTagCamera
    feature_extraction: FeatureExtraction
    fixed_extraction: FeatureExtraction | None
    correction: KnownTagCorrection | None
    law: VisualServoLaw
    estimator: PoseEstimator
    tca: TensionCorrection
    monitor: StabilityMonitor
    logger: StreamLogger | None
    models: Models
    track: Track
    s_desired: np.ndarray
    initial_lengths: np.ndarray


def make_tracking_diagram(
    scenario: TrackingScenario, models: Models | None = None, signals_dir=None
):
    """Builds the tracking diagram (Fig. 4 with the robot, the two-tag camera
    and the known-tag correction). Returns (diagram, TrackingHandles). With
    signals_dir, a StreamLogger writes the signals there in chunks."""
    scenario = scenario.resolved()
    scenario.validate()
    models = models or make_models(scenario)
    robot, nominal = models.true_robot, models.nominal_robot
    m = robot.num_cables
    T, latency = scenario.control_period, scenario.latency_s
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    lengths0 = initial_lengths(scenario, robot)
    s_star = desired_features(scenario)
    dp_WP0_hat = np.asarray(scenario.initial_estimate_error_m, dtype=float)
    track = Track(scenario.track)
    fixed = scenario.fixed_tag
    X_WT2 = fixed.X_WT.to_rigid_transform("fixed_tag.X_WT") if fixed.enabled else None

    true_camera = dataclasses.replace(scenario.camera, period_s=T)
    true_camera.X_PC = pose_config(models.true_X_PC)
    if scenario.ideal:
        true_camera.pixel_noise_std_px = 0.0
    nominal_camera = dataclasses.replace(scenario.camera, period_s=T)

    b = DiagramBuilder()
    plant = b.AddNamedSystem("CablePlant", CablePlant(robot))
    winches = b.AddNamedSystem(
        "Winches", Winches.from_robot(robot, initial_lengths=lengths0)
    )
    sensors = b.AddNamedSystem(
        "TensionSensors",
        TensionSensors.from_robot(
            robot, period=scenario.tca_period, seed=scenario.seed, ideal=scenario.ideal
        ),
    )
    mobile = b.AddNamedSystem("MobileRobot", MobileRobot(track))
    camera = b.AddNamedSystem(
        "Camera", TwoTagCamera(true_camera, X_WT2, fixed_margin_px=fixed.margin_px)
    )
    b.Connect(plant.X_WP_output, camera.X_WP_input)
    b.Connect(mobile.X_WT_output, camera.X_WT_input)
    features = b.AddNamedSystem(
        "FeatureExtraction",
        FeatureExtraction(nominal_camera, source="corners", offset=latency / 2),
    )
    b.Connect(camera.corners_output, features.corners_input)
    b.Connect(camera.visible_output, features.corners_visible_input)
    law = b.AddNamedSystem(
        "VisualServoLaw",
        VisualServoLaw(T, scenario.lambda_gain, s_star, scenario.adaptive, latency),
    )
    adjoint = b.AddNamedSystem("Adjoint", Adjoint(models.nominal_X_PC))
    jac = b.AddNamedSystem("CableJacobian", CableJacobian(nominal))
    estimator = b.AddNamedSystem(
        "PoseEstimator",
        PoseEstimator(
            T,
            RigidTransform(X_WP0.rotation(), X_WP0.translation() + dp_WP0_hat),
            with_correction=fixed.enabled,
            offset=latency,
        ),
    )
    fixed_features = correction = None
    if fixed.enabled:
        fixed_camera = dataclasses.replace(nominal_camera, tag_id=fixed.tag_id)
        fixed_features = b.AddNamedSystem(
            "FixedTagExtraction",
            FeatureExtraction(fixed_camera, source="corners", offset=latency / 2),
        )
        b.Connect(camera.fixed_corners_output, fixed_features.corners_input)
        b.Connect(camera.fixed_visible_output, fixed_features.corners_visible_input)
        correction = b.AddNamedSystem(
            "KnownTagCorrection", KnownTagCorrection(X_WT2, models.nominal_X_PC)
        )
        b.Connect(fixed_features.X_CT_output, correction.X_CT2_input)
        b.Connect(fixed_features.visible_output, correction.visible_input)
        b.Connect(correction.X_WP_correction_output, estimator.X_WP_correction_input)
        b.Connect(correction.correction_valid_output, estimator.correction_valid_input)
    tca = b.AddNamedSystem(
        "TensionCorrection",
        TensionCorrection(
            scenario.tca_period,
            m,
            scenario.tca.tau_threshold_N,
            scenario.tca.k_c,
            enabled=scenario.tca.enabled,
            offset=latency / 2,
        ),
    )
    adder = b.AddNamedSystem("VS+TCA", Adder(2, m))
    monitor = b.AddNamedSystem(
        "StabilityMonitor", StabilityMonitor(models, scenario, moving_tag=True)
    )
    for name in ("features", "depth", "theta_u_CdC", "visible"):
        b.Connect(features.GetOutputPort(name), law.GetInputPort(name))
    b.Connect(law.V_C_C_output, adjoint.V_C_C_input)
    b.Connect(adjoint.V_P_P_output, jac.V_P_P_input)
    b.Connect(adjoint.V_P_P_output, estimator.V_P_P_input)
    b.Connect(estimator.X_WP_hat_output, jac.X_WP_hat_input)
    b.Connect(plant.tension_output, sensors.tension_true_input)
    b.Connect(sensors.tension_measured_output, tca.tension_measured_input)
    b.Connect(jac.cable_velocity_output, adder.get_input_port(0))
    b.Connect(tca.cable_velocity_correction_output, adder.get_input_port(1))
    b.Connect(adder.get_output_port(), winches.cable_velocity_command_input)
    b.Connect(add_cable_length_feed(b, winches), plant.cable_length_input)
    b.Connect(plant.X_WP_output, monitor.X_WP_input)
    b.Connect(estimator.X_WP_hat_output, monitor.X_WP_hat_input)
    b.Connect(mobile.X_WT_output, monitor.X_WT_input)
    for name in ("features", "depth", "theta_u_CdC"):
        b.Connect(features.GetOutputPort(name), monitor.GetInputPort(name))
    b.Connect(sensors.tension_measured_output, monitor.tension_measured_input)

    logger = None
    if signals_dir is not None:
        ports = {
            "state": plant.state_output,
            "cable_length": winches.cable_length_output,
            "tension_true": plant.tension_output,
            "tension_measured": sensors.tension_measured_output,
            "cable_velocity_tca": tca.cable_velocity_correction_output,
            "p_WP_hat": estimator.p_WP_hat_output,
            "quat_WP_hat": estimator.quat_WP_hat_output,
            "features": features.features_output,
            "image_point": features.image_point_output,
            "target_visible": features.visible_output,
            "p_WT": mobile.p_WT_output,
            "track_phase": mobile.track_phase_output,
            "stability": monitor.stability_output,
        }
        if fixed_features is not None:
            ports["fixed_tag_visible"] = fixed_features.visible_output
        logger = b.AddNamedSystem(
            "StreamLogger",
            StreamLogger(
                {k: p.size() for k, p in ports.items()},
                scenario.log_period,
                signals_dir,
                chunk_rows=scenario.chunk_rows,
            ),
        )
        for k, p in ports.items():
            b.Connect(p, logger.inputs[k])

    diagram = b.Build()
    diagram.set_name("Tracking")
    return diagram, TrackingHandles(
        plant=plant,
        winches=winches,
        sensors=sensors,
        robot=mobile,
        camera=camera,
        feature_extraction=features,
        fixed_extraction=fixed_features,
        correction=correction,
        law=law,
        estimator=estimator,
        tca=tca,
        monitor=monitor,
        logger=logger,
        models=models,
        track=track,
        s_desired=s_star,
        initial_lengths=lengths0,
    )
