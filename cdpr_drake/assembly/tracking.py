"""The tracking diagram (paper Sec. IV-D): Fig. 4, made of the same parts as
closed_loop.py, with the tag carried by a mobile robot round a track.

Its own parts: `add_moving_target` (the MobileRobot, whose tag pose X_WT is
a function of time), `add_two_tag_camera` (a TwoTagCamera in the place of
the Camera: it sees the robot's tag and a fixed tag of known pose X_WT2),
`add_known_tag_correction` (the fixed tag's FeatureExtraction and the
KnownTagCorrection that resets the pose estimate whenever that tag is
seen), `add_stability_monitor` (Π of eq. 10 online, which the tracking run's
failure rule reads) and `add_stream_logger` (the signals to disk in chunks).
Everything else is the shared parts, so a tracking scenario gets the
tension management it asks for (TCA, TDA or none) and its faults (the
camera faults act on the robot's tag, not the fixed one). The rendered
camera is refused by the tracking scenario's check: it has no moving tag.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import (
    DiagramBuilder,
    LeafSystem,
    OutputPort,
)

from cdpr_drake.assembly.closed_loop import (
    desired_features,
    initial_lengths,
    signal_ports,
)
from cdpr_drake.assembly.parts import (
    CameraParts,
    add_cable_robot,
    add_feature_extraction,
    add_servo_loop,
    add_tension_management,
    camera_configs,
    export_outputs,
    fault_systems,
)
from cdpr_drake.model.scenario import Models, make_models
from cdpr_drake.model.tracking import Track, TrackingScenario
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
)
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.stability import StabilityMonitor
from cdpr_drake.systems.streamlog import StreamLogger
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tda import TdaLengthCorrection, TensionDistribution
from cdpr_drake.systems.tracking import KnownTagCorrection, MobileRobot, TwoTagCamera
from cdpr_drake.systems.winches import Winches


@dataclasses.dataclass
class TrackingHandles:
    """The systems and ports of the tracking diagram that a caller reads."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    robot: MobileRobot
    camera: TwoTagCamera
    feature_extraction: FeatureExtraction
    fixed_extraction: FeatureExtraction | None
    correction: KnownTagCorrection | None
    # The VisualServoLaw, or the caller's system in its place.
    law: LeafSystem
    estimator: PoseEstimator
    # None with tension_management "tda", which has the two below instead.
    tca: TensionCorrection | None
    monitor: StabilityMonitor
    logger: StreamLogger | None
    models: Models
    track: Track
    s_desired: np.ndarray
    initial_lengths: np.ndarray
    # The resolved scenario built, for the settled start (set_settled_state).
    scenario: TrackingScenario | None = None
    # The output ports of the signals, by name (make_tracking_diagram
    # exports them): closed_loop.SIGNALS and TRACKING_SIGNALS.
    ports: dict = dataclasses.field(default_factory=dict)
    # The fault systems inserted, by place: "camera", "sensor", "winch", "cable".
    faults: dict = dataclasses.field(default_factory=dict)
    tda: TensionDistribution | None = None
    tda_correction: TdaLengthCorrection | None = None
    adjoint: Adjoint | None = None
    jacobian: CableJacobian | None = None


# The signals of the tracking diagram besides closed_loop.SIGNALS: name ->
# (what, unit).
TRACKING_SIGNALS = {
    "X_WT": ("the robot's tag pose in W (RigidTransform)", "m"),
    "p_WT": ("the robot's tag position in W", "m"),
    "track_phase": ("laps run since the start", "1"),
    "stability": ("[smallest eigenvalue of Π's symmetric part, taut cables]", "1"),
    "fixed_tag_visible": ("1 if the fixed tag was detected, else 0", "1"),
}


# The signals streamed to disk, in their order (fixed_tag_visible only with
# the fixed tag, tension_desired only with the TDA).
STREAMED_SIGNALS = (
    "state",
    "cable_length",
    "tension_true",
    "tension_measured",
    "cable_velocity_tca",
    "p_WP_hat",
    "quat_WP_hat",
    "features",
    "image_point",
    "target_visible",
    "p_WT",
    "track_phase",
    "stability",
    "fixed_tag_visible",
    "tension_desired",
)


def add_moving_target(builder: DiagramBuilder, track: Track) -> MobileRobot:
    """Adds the "MobileRobot" that carries the servoed tag round `track` at
    constant speed. Returns it; its outputs X_WT, p_WT and track_phase are
    left for the caller."""
    return builder.AddNamedSystem("MobileRobot", MobileRobot(track))


def add_two_tag_camera(
    builder: DiagramBuilder,
    scenario: TrackingScenario,
    models: Models,
    X_WP: OutputPort,
    X_WT: OutputPort,
    X_WT2: RigidTransform | None,
) -> CameraParts:
    """Adds a TwoTagCamera ("Camera") on the platform of pose X_WP that sees
    the robot's tag at X_WT and the fixed tag at X_WT2 (None: no fixed tag),
    then the camera faults and FeatureExtraction of the robot's tag
    (add_feature_extraction). Returns CameraParts; the fixed tag's corners
    are for add_known_tag_correction."""
    true_camera, _ = camera_configs(scenario, models)
    camera = builder.AddNamedSystem(
        "Camera",
        TwoTagCamera(true_camera, X_WT2, fixed_margin_px=scenario.fixed_tag.margin_px),
    )
    builder.Connect(X_WP, camera.X_WP_input)
    builder.Connect(X_WT, camera.X_WT_input)
    parts = add_feature_extraction(
        builder, scenario, models, camera.corners_output, camera.visible_output
    )
    parts.camera = camera
    return parts


@dataclasses.dataclass
class KnownTag:
    """What add_known_tag_correction added."""

    extraction: FeatureExtraction
    correction: KnownTagCorrection


def add_known_tag_correction(
    builder: DiagramBuilder,
    scenario: TrackingScenario,
    models: Models,
    camera: TwoTagCamera,
    estimator: PoseEstimator,
    X_WT2: RigidTransform,
) -> KnownTag:
    """Adds the fixed tag's FeatureExtraction ("FixedTagExtraction", on the
    camera's fixed-tag corners) and the "KnownTagCorrection" that turns its
    X_CT2 into X̂_WP = X_WT2 · X_CT2⁻¹ · X̂_PC⁻¹, connected to the correction
    inputs of `estimator` (made with with_correction). Returns a KnownTag."""
    _, nominal_camera = camera_configs(scenario, models)
    fixed_camera = dataclasses.replace(nominal_camera, tag_id=scenario.fixed_tag.tag_id)
    extraction = builder.AddNamedSystem(
        "FixedTagExtraction",
        FeatureExtraction(
            fixed_camera, source="corners", offset=scenario.latency_s / 2
        ),
    )
    builder.Connect(camera.fixed_corners_output, extraction.corners_input)
    builder.Connect(camera.fixed_visible_output, extraction.corners_visible_input)
    correction = builder.AddNamedSystem(
        "KnownTagCorrection", KnownTagCorrection(X_WT2, models.nominal_X_PC)
    )
    builder.Connect(extraction.X_CT_output, correction.X_CT2_input)
    builder.Connect(extraction.visible_output, correction.visible_input)
    builder.Connect(correction.X_WP_correction_output, estimator.X_WP_correction_input)
    builder.Connect(
        correction.correction_valid_output, estimator.correction_valid_input
    )
    return KnownTag(extraction=extraction, correction=correction)


def add_stability_monitor(
    builder: DiagramBuilder,
    scenario: TrackingScenario,
    models: Models,
    ports: dict,
) -> StabilityMonitor:
    """Adds the "StabilityMonitor" (Π of eq. 10, with the moving tag) on the
    named `ports` (X_WP, X_WP_hat, X_WT, features, depth, theta_u_CdC,
    tension_measured). Returns it; its output stability is computed only
    when evaluated."""
    monitor = builder.AddNamedSystem(
        "StabilityMonitor", StabilityMonitor(models, scenario, moving_tag=True)
    )
    for name in (
        "X_WP",
        "X_WP_hat",
        "X_WT",
        "features",
        "depth",
        "theta_u_CdC",
        "tension_measured",
    ):
        builder.Connect(ports[name], monitor.GetInputPort(name))
    return monitor


def add_stream_logger(
    builder: DiagramBuilder,
    scenario: TrackingScenario,
    ports: dict,
    signals_dir,
) -> StreamLogger:
    """Adds a "StreamLogger" that writes the named vector `ports` to
    signals_dir in chunks of scenario.chunk_rows rows, every log period.
    Returns it (call its flush() after the simulation)."""
    logger = builder.AddNamedSystem(
        "StreamLogger",
        StreamLogger(
            {k: p.size() for k, p in ports.items()},
            scenario.log_period,
            signals_dir,
            chunk_rows=scenario.chunk_rows,
        ),
    )
    for k, p in ports.items():
        builder.Connect(p, logger.inputs[k])
    return logger


def add_tracking_loop(
    builder: DiagramBuilder,
    scenario: TrackingScenario,
    models: Models | None = None,
    signals_dir=None,
    *,
    law: LeafSystem | None = None,
) -> TrackingHandles:
    """Adds the tracking diagram of a scenario into `builder` and returns its
    TrackingHandles (handles.ports: the signals, by name). With
    signals_dir, a StreamLogger writes the STREAMED_SIGNALS there. `law`
    replaces the VisualServoLaw (add_servo_loop). Start it with
    closed_loop.set_settled_state, as an E-type run."""
    scenario = scenario.resolved()
    scenario.validate()
    models = models or make_models(scenario)
    lengths0 = initial_lengths(scenario, models.true_robot)
    s_star = desired_features(scenario)
    track = Track(scenario.track)
    fixed = scenario.fixed_tag
    X_WT2 = fixed.X_WT.to_rigid_transform("fixed_tag.X_WT") if fixed.enabled else None
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    # The estimate starts off by initial_estimate_error_m, for the known tag
    # to remove.
    dp_WP0_hat = np.asarray(scenario.initial_estimate_error_m, dtype=float)
    X_WP0_hat = RigidTransform(X_WP0.rotation(), X_WP0.translation() + dp_WP0_hat)

    robot = add_cable_robot(
        builder,
        models.true_robot,
        lengths0,
        sensor_period=scenario.tension_period,
        seed=scenario.seed,
        ideal=scenario.ideal,
        faults=scenario.faults,
    )
    target = add_moving_target(builder, track)
    camera = add_two_tag_camera(
        builder, scenario, models, robot.plant.X_WP_output, target.X_WT_output, X_WT2
    )
    servo = add_servo_loop(
        builder,
        scenario,
        models,
        camera.feature_extraction,
        s_desired=s_star,
        X_WP0_hat=X_WP0_hat,
        with_correction=fixed.enabled,
        law=law,
    )
    known = None
    if fixed.enabled:
        known = add_known_tag_correction(
            builder, scenario, models, camera.camera, servo.estimator, X_WT2
        )
    tension = add_tension_management(
        builder,
        scenario,
        models,
        tension_measured=robot.tension_measured_output,
        X_WP_hat=servo.X_WP_hat_output,
        cable_velocity_vs=servo.cable_velocity_output,
    )
    builder.Connect(tension.command_output, robot.cable_velocity_command_input)
    ports = signal_ports(robot, camera, servo, tension)
    ports.update(
        X_WT=target.X_WT_output,
        p_WT=target.p_WT_output,
        track_phase=target.track_phase_output,
    )
    monitor = add_stability_monitor(builder, scenario, models, ports)
    ports["stability"] = monitor.stability_output
    if known is not None:
        ports["fixed_tag_visible"] = known.extraction.visible_output
    logger = None
    if signals_dir is not None:
        streamed = {k: ports[k] for k in STREAMED_SIGNALS if k in ports}
        logger = add_stream_logger(builder, scenario, streamed, signals_dir)
    return TrackingHandles(
        plant=robot.plant,
        winches=robot.winches,
        sensors=robot.sensors,
        robot=target,
        camera=camera.camera,
        feature_extraction=camera.feature_extraction,
        fixed_extraction=known.extraction if known is not None else None,
        correction=known.correction if known is not None else None,
        law=servo.law,
        estimator=servo.estimator,
        tca=tension.tca,
        monitor=monitor,
        logger=logger,
        models=models,
        track=track,
        s_desired=s_star,
        initial_lengths=lengths0,
        scenario=scenario,
        ports=ports,
        faults=fault_systems(robot, camera),
        tda=tension.tda,
        tda_correction=tension.tda_correction,
        adjoint=servo.adjoint,
        jacobian=servo.jacobian,
    )


def make_tracking_diagram(
    scenario: TrackingScenario, models: Models | None = None, signals_dir=None
):
    """Builds the tracking diagram (add_tracking_loop), every signal of
    handles.ports exported under its name. Returns (diagram,
    TrackingHandles). With signals_dir, a StreamLogger writes the signals
    there in chunks."""
    builder = DiagramBuilder()
    handles = add_tracking_loop(builder, scenario, models, signals_dir)
    export_outputs(builder, handles.ports)
    diagram = builder.Build()
    diagram.set_name("Tracking")
    return diagram, handles
