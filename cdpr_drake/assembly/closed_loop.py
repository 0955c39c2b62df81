"""The paper's Fig. 4 as one Drake Diagram: 2½D visual servoing of the CDPR
with the tension correction algorithm, discrete controller, continuous plant.

`make_diagram(scenario)` is a plain function (manipulation/station.py style)
that adds every block with the name it has in Fig. 4 and returns the diagram
and handles; `run(scenario, out)` builds, simulates and writes the run
directory (hardware_sim.py style).

Timing. The controller is sampled at T = 1 / control_rate_hz. At t_k = k T
the camera exposes a frame; FeatureExtraction processes it at t_k + latency/2
and the VisualServoLaw and the PoseEstimator update at t_k + latency, so the
command computed from the frame of t_k is applied from t_k + latency until
the next one (a zero-order hold). Drake evaluates all discrete updates of one
instant from the state before that instant, so without these offsets each
sampled stage would add a whole period of delay. The tension sensors sample
at the TCA rate and the TCA updates latency/2 after them. The VS and TCA
outputs are both held, so their sum into the winches is held too.

Stability. The criterion of eq. 10 (Π, and the number of taut cables) is
not a block of the E-type diagram: `logged_signals` computes it after the
run from the logged poses, features and tensions, with
stability.stability_batch. Speed: Π is computed after the run from
the logs in one vectorised pass — it feeds nothing in the loop, and the
online monitor cost ~13% of the E4 loop. StabilityMonitor, the online form,
is for the tracking runs (tracking.py), whose failure rule reads Π during
the run.
"""

import dataclasses

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput

from cdpr_drake.model.camera import pose_config
from cdpr_drake.model.faults import CAMERA_KINDS, SENSOR_KINDS, WINCH_KINDS
from cdpr_drake.model.features import (
    features_from_pose,
)
from cdpr_drake.model.kinematics import (
    pretensioned_lengths,
    unstretched_lengths,
)
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.scenario import Models, Scenario, make_models
from cdpr_drake.model.tda import tension_distribution
from cdpr_drake.systems.camera import GeometricCamera, add_rendered_camera
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
)
from cdpr_drake.systems.faults import (
    CableBreak,
    CameraFaults,
    SensorFaults,
    WinchFaults,
)
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tda import TdaLengthCorrection, TensionDistribution
from cdpr_drake.systems.winches import Winches, add_cable_length_feed


@dataclasses.dataclass
class Handles:
    """The systems and loggers that callers of make_diagram read."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    feature_extraction: FeatureExtraction
    law: VisualServoLaw
    estimator: PoseEstimator
    # None with tension_management "tda", which has the two below instead.
    tca: TensionCorrection | None
    loggers: dict
    models: Models
    s_desired: np.ndarray
    initial_lengths: np.ndarray
    # The fault systems inserted, by place: "camera", "sensor", "winch", "cable".
    faults: dict = dataclasses.field(default_factory=dict)
    # The rendered camera's annotated video, when make_diagram got an out_dir.
    camera_video: object = None
    # With tension_management "tda": the TDA and its length correction.
    tda: TensionDistribution | None = None
    tda_correction: TdaLengthCorrection | None = None
    # The scenario built, for what logged_signals computes from the logs.
    scenario: Scenario | None = None


def initial_lengths(scenario: Scenario, robot: Robot) -> np.ndarray:
    """Every cable pretensioned at the initial pose (static solution), then
    the slack cables lengthened by slack_m (paper Sec. IV-B).

    Pretension "maxmin" maximises the smallest tension; "tda" takes the
    TDA's tensions closest to tda.tau_ref_N, at least pretension_min_N, so
    a fully-constrained robot is not pretensioned up to τ_max."""
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    try:
        if scenario.pretension == "tda":
            tau = tension_distribution(
                robot, X_WP0, scenario.pretension_min_N, tau_ref=scenario.tda.tau_ref_N
            )
            if tau is None:
                raise ValueError("no TDA tensions")
            l = unstretched_lengths(robot, X_WP0, tau)
        else:
            l, _ = pretensioned_lengths(robot, X_WP0, tau_min=scenario.pretension_min_N)
    except ValueError:  # the true robot (model errors) cannot hold it
        from cdpr_drake.common.errors import ConfigError

        raise ConfigError(
            f"initial_pose: the true robot (model errors of seed {scenario.seed}) "
            f"cannot hold the platform there with every tension ≥ "
            f"{scenario.pretension_min_N} N"
        ) from None
    for c in scenario.slack_cables:
        if not 1 <= c <= robot.num_cables:
            from cdpr_drake.common.errors import ConfigError

            raise ConfigError(
                f"slack_cables: expected cable numbers 1 to {robot.num_cables}, got {c}"
            )
        l[c - 1] += scenario.slack_m
    return l


def settled_state(scenario: Scenario, robot: Robot, lengths) -> np.ndarray:
    """The plant state after settling for settle_s at fixed lengths from the
    initial pose, so a run starts at rest on the cables that hold it."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(CablePlant(robot))
    source = builder.AddSystem(ConstantVectorSource(np.asarray(lengths)))
    builder.Connect(source.get_output_port(), plant.cable_length_input)
    simulator = Simulator(builder.Build())
    ApplySimulatorConfig(scenario.simulator, simulator)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.set_state(context, scenario.initial_pose.to_rigid_transform())
    simulator.AdvanceTo(scenario.settle_s)
    x = context.get_continuous_state_vector().CopyToVector()
    x[7:] = 0.0  # what is left of the settling motion is below a µm/s
    return x


def desired_features(scenario: Scenario) -> np.ndarray:
    """s* = [0, 0, 0, x*, y*, 0]: the features of the desired tag pose."""
    X_CdT = scenario.camera.X_CdT_transform()
    s, _, _ = features_from_pose(X_CdT, X_CdT)
    return s


def make_diagram(
    scenario: Scenario, models: Models | None = None, meshcat=None, out_dir=None
):
    """Builds Fig. 4 from a scenario. Returns (diagram, Handles).

    With a Meshcat, the run is drawn there (and can be recorded); with an
    out_dir, a rendered camera's frames are also saved there as an annotated
    video and a contact sheet."""
    scenario.validate()
    models = models or make_models(scenario)
    robot, nominal = models.true_robot, models.nominal_robot
    m = robot.num_cables
    T = scenario.control_period
    latency = scenario.latency_s
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    lengths0 = initial_lengths(scenario, robot)
    s_star = desired_features(scenario)

    true_camera = dataclasses.replace(scenario.camera, period_s=T)
    true_camera.X_PC = pose_config(models.true_X_PC)
    if scenario.ideal:
        true_camera.pixel_noise_std_px = 0.0
    nominal_camera = dataclasses.replace(scenario.camera, period_s=T)

    builder = DiagramBuilder()
    camera_video = None
    plant = builder.AddNamedSystem("CablePlant", CablePlant(robot))
    winches = builder.AddNamedSystem(
        "Winches", Winches.from_robot(robot, initial_lengths=lengths0)
    )
    sensors = builder.AddNamedSystem(
        "TensionSensors",
        TensionSensors.from_robot(
            robot,
            period=scenario.tension_period,
            seed=scenario.seed,
            ideal=scenario.ideal,
        ),
    )
    kinds = {f.kind for f in scenario.faults}
    fault_systems = {}
    if kinds & set(CAMERA_KINDS):
        k = true_camera.intrinsics
        fault_systems["camera"] = builder.AddNamedSystem(
            "CameraFaults",
            CameraFaults(
                T,
                scenario.faults,
                scenario.seed,
                source="image" if true_camera.mode == "rendered" else "corners",
                size=(k.width, k.height),
            ),
        )
    camera_faults = fault_systems.get("camera")
    if true_camera.mode == "rendered":
        image = add_rendered_camera(builder, plant.X_WP_output, true_camera)
        features = builder.AddNamedSystem(
            "FeatureExtraction",
            FeatureExtraction(nominal_camera, source="image", offset=latency / 2),
        )
        if camera_faults is not None:
            builder.Connect(image, camera_faults.rgb_image_input)
            image = camera_faults.rgb_image_output
        builder.Connect(image, features.rgb_image_input)
        if out_dir is not None:
            from cdpr_drake.systems.visualizer import add_camera_video

            camera_video = add_camera_video(
                builder,
                nominal_camera,
                image,
                features.X_CT_output,
                features.visible_output,
                out_dir,
                offset=latency / 2,
            )
    else:
        camera = builder.AddNamedSystem("Camera", GeometricCamera(true_camera))
        builder.Connect(plant.X_WP_output, camera.X_WP_input)
        features = builder.AddNamedSystem(
            "FeatureExtraction",
            FeatureExtraction(nominal_camera, source="corners", offset=latency / 2),
        )
        corners, visible = camera.corners_output, camera.visible_output
        if camera_faults is not None:
            builder.Connect(corners, camera_faults.corners_input)
            builder.Connect(visible, camera_faults.visible_input)
            corners = camera_faults.corners_output
            visible = camera_faults.visible_output
        builder.Connect(corners, features.corners_input)
        builder.Connect(visible, features.corners_visible_input)
    law = builder.AddNamedSystem(
        "VisualServoLaw",
        VisualServoLaw(
            T, scenario.lambda_gain, s_star, scenario.adaptive, offset=latency
        ),
    )
    adjoint = builder.AddNamedSystem("Adjoint", Adjoint(models.nominal_X_PC))
    jac = builder.AddNamedSystem("CableJacobian", CableJacobian(nominal))
    estimator = builder.AddNamedSystem(
        "PoseEstimator", PoseEstimator(T, X_WP0, offset=latency)
    )
    tca = tda = tda_correction = None
    if scenario.tension_management == "tda":
        # The TDA at the estimate of this period's start (the estimator
        # updates at t_k + latency), then the correction, latency/2 after
        # the sensors as the TCA.
        tda = builder.AddNamedSystem(
            "TensionDistribution",
            TensionDistribution(
                nominal,
                scenario.tda_period,
                scenario.tda.tau_lb_N,
                nominal.max_tension,
                scenario.tda.tau_ref_N,
                offset=latency / 4,
            ),
        )
        tda_correction = builder.AddNamedSystem(
            "TdaLengthCorrection",
            TdaLengthCorrection(
                scenario.tda_period,
                nominal,
                scenario.tda.k,
                scenario.tda.deadband_N,
                offset=latency / 2,
            ),
        )
        correction = tda_correction.cable_velocity_correction_output
    else:
        # "none", or "tca" with tca.enabled false: the TCA that never acts.
        tca = builder.AddNamedSystem(
            "TensionCorrection",
            TensionCorrection(
                scenario.tca_period,
                m,
                scenario.tca.tau_threshold_N,
                scenario.tca.k_c,
                enabled=scenario.tca_active,
                offset=latency / 2,
            ),
        )
        correction = tca.cable_velocity_correction_output
    adder = builder.AddNamedSystem(
        "VS+TDA" if tda is not None else "VS+TCA", Adder(2, m)
    )
    for name in ("features", "depth", "theta_u_CdC", "visible"):
        builder.Connect(features.GetOutputPort(name), law.GetInputPort(name))
    builder.Connect(law.V_C_C_output, adjoint.V_C_C_input)
    builder.Connect(adjoint.V_P_P_output, jac.V_P_P_input)
    builder.Connect(adjoint.V_P_P_output, estimator.V_P_P_input)
    builder.Connect(estimator.X_WP_hat_output, jac.X_WP_hat_input)
    builder.Connect(plant.tension_output, sensors.tension_true_input)
    # The readings the controller gets, after the sensor faults if any.
    tension_measured = sensors.tension_measured_output
    if kinds & set(SENSOR_KINDS):
        fault_systems["sensor"] = builder.AddNamedSystem(
            "SensorFaults", SensorFaults(m, scenario.faults)
        )
        builder.Connect(
            tension_measured, fault_systems["sensor"].tension_measured_input
        )
        tension_measured = fault_systems["sensor"].tension_measured_output
    if tda is not None:
        builder.Connect(estimator.X_WP_hat_output, tda.X_WP_hat_input)
        builder.Connect(tension_measured, tda_correction.tension_measured_input)
        builder.Connect(
            tda.tension_desired_output, tda_correction.tension_desired_input
        )
    else:
        builder.Connect(tension_measured, tca.tension_measured_input)
    builder.Connect(jac.cable_velocity_output, adder.get_input_port(0))
    builder.Connect(correction, adder.get_input_port(1))
    command = adder.get_output_port()
    if kinds & set(WINCH_KINDS):
        fault_systems["winch"] = builder.AddNamedSystem(
            "WinchFaults", WinchFaults(m, scenario.faults)
        )
        builder.Connect(command, fault_systems["winch"].cable_velocity_command_input)
        command = fault_systems["winch"].cable_velocity_command_output
    builder.Connect(command, winches.cable_velocity_command_input)
    lengths = add_cable_length_feed(builder, winches)
    if "cable_break" in kinds:
        fault_systems["cable"] = builder.AddNamedSystem(
            "CableBreak", CableBreak(m, scenario.faults)
        )
        builder.Connect(lengths, fault_systems["cable"].cable_length_input)
        lengths = fault_systems["cable"].cable_length_output
    builder.Connect(lengths, plant.cable_length_input)

    period = scenario.log_period
    log = {
        "cable_length": winches.cable_length_output,
        "cable_velocity": winches.cable_velocity_output,
        "cable_velocity_vs": jac.cable_velocity_output,
        # The tension management's δl̇, the TDA's correction in "tda" mode.
        "cable_velocity_tca": correction,
        "tension_true": plant.tension_output,
        "tension_measured": tension_measured,
        "state": plant.state_output,
        "p_WP_hat": estimator.p_WP_hat_output,
        "quat_WP_hat": estimator.quat_WP_hat_output,
        "features": features.features_output,
        "depth": features.depth_output,
        "theta_u_CdC": features.theta_u_output,
        "image_point": features.image_point_output,
        "target_visible": features.visible_output,
    }
    if tda is not None:
        log["tension_desired"] = tda.tension_desired_output
    loggers = {k: LogVectorOutput(port, builder, period) for k, port in log.items()}
    for logger, name in zip(loggers.values(), loggers, strict=True):
        logger.set_name(f"log_{name}")

    if meshcat is not None:
        from cdpr_drake.systems.visualizer import add_visualizer

        add_visualizer(
            builder,
            meshcat,
            robot,
            plant.X_WP_output,
            plant.tension_output,
            estimator.X_WP_hat_output,
            tau_threshold=scenario.tca.tau_threshold_N,
            X_WT=scenario.camera.X_WT_transform(),
            X_PC=models.true_X_PC,
            camera_intrinsics=scenario.camera.intrinsics,
        )

    diagram = builder.Build()
    diagram.set_name(f"Fig4_{scenario.experiment}")
    handles = Handles(
        plant=plant,
        winches=winches,
        sensors=sensors,
        feature_extraction=features,
        law=law,
        estimator=estimator,
        tca=tca,
        loggers=loggers,
        models=models,
        s_desired=s_star,
        initial_lengths=lengths0,
        faults=fault_systems,
        camera_video=camera_video,
        tda=tda,
        tda_correction=tda_correction,
        scenario=scenario,
    )
    return diagram, handles


# The blocks of the paper's Fig. 4, by the names make_diagram gives them.
FIG4_BLOCKS = (
    "Camera",
    "FeatureExtraction",
    "VisualServoLaw",
    "Adjoint",
    "CableJacobian",
    "PoseEstimator",
    "TensionCorrection",
    "Winches",
    "CablePlant",
    "TensionSensors",
)
