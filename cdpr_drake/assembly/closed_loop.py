"""The paper's Fig. 4 as one Drake Diagram: 2½D visual servoing of the CDPR
with the tension correction algorithm, discrete controller, continuous plant.

`add_closed_loop(builder, scenario)` adds Fig. 4 into a caller's
DiagramBuilder as a short list of parts (parts.py), each block under the
name it has in Fig. 4, and returns Handles; `make_diagram(scenario)` is a
builder, that call, the signals exported as named output ports (SIGNALS),
and Build() (manipulation/station.py style). `set_settled_state` and
`settled_context` give the start every run has, so that a plain pydrake
Simulator runs the diagram as simulation.closed_loop.simulate does.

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
not a block of the E-type diagram: it feeds nothing in the loop, so
simulation.closed_loop computes it after the run from the logged poses,
features and tensions in one vectorised pass (stability.stability_batch).
StabilityMonitor, the online form, is for the tracking runs (tracking.py),
whose failure rule reads Π during the run.
"""

import dataclasses

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from cdpr_drake.assembly.parts import (
    CableRobot,
    CameraParts,
    ServoLoop,
    TensionManagement,
    add_cable_robot,
    add_camera,
    add_loggers,
    add_servo_loop,
    add_tension_management,
    add_visualization,
    export_outputs,
    fault_systems,
    robot_dense_spec,
)
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.features import features_from_pose
from cdpr_drake.model.kinematics import pretensioned_lengths, unstretched_lengths
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.scenario import Models, Scenario, make_models
from cdpr_drake.model.tda import tension_distribution
from cdpr_drake.systems.control import Adjoint, CableJacobian, PoseEstimator
from cdpr_drake.systems.feature_extraction import FeatureExtraction
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tda import TdaLengthCorrection, TensionDistribution
from cdpr_drake.systems.winches import Winches


@dataclasses.dataclass
class Handles:
    """The systems, ports and loggers of Fig. 4 that a caller reads."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    feature_extraction: FeatureExtraction
    # The VisualServoLaw, or the caller's system in its place.
    law: LeafSystem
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
    # The scenario built, for the settled start and what is computed after
    # the run from the logs.
    scenario: Scenario | None = None
    # The output ports of SIGNALS, by name (make_diagram exports them).
    ports: dict = dataclasses.field(default_factory=dict)
    adjoint: Adjoint | None = None
    jacobian: CableJacobian | None = None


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
        raise ConfigError(
            f"initial_pose: the true robot (model errors of seed {scenario.seed}) "
            f"cannot hold the platform there with every tension ≥ "
            f"{scenario.pretension_min_N} N"
        ) from None
    for c in scenario.slack_cables:
        if not 1 <= c <= robot.num_cables:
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


def set_settled_state(handles, root_context: Context) -> np.ndarray:
    """Writes the start of every run into `root_context` (a context of the
    diagram that holds handles.plant): the plant state after settling for
    settle_s at the initial lengths (settled_state). Returns that state.
    Works with the Handles of Fig. 4 and the TrackingHandles alike."""
    x0 = settled_state(
        handles.scenario, handles.models.true_robot, handles.initial_lengths
    )
    context = handles.plant.GetMyMutableContextFromRoot(root_context)
    context.SetContinuousState(x0)
    return x0


def settled_context(diagram: Diagram, handles) -> Context:
    """A new context of `diagram` at the settled start (set_settled_state),
    for a plain Simulator: Simulator(diagram, settled_context(diagram, h))
    runs as simulation.closed_loop.simulate does."""
    context = diagram.CreateDefaultContext()
    set_settled_state(handles, context)
    return context


def desired_features(scenario: Scenario) -> np.ndarray:
    """s* = [0, 0, 0, x*, y*, 0]: the features of the desired tag pose."""
    X_CdT = scenario.camera.X_CdT_transform()
    s, _, _ = features_from_pose(X_CdT, X_CdT)
    return s


def add_closed_loop(
    builder: DiagramBuilder,
    scenario: Scenario,
    models: Models | None = None,
    meshcat=None,
    out_dir=None,
    *,
    law: LeafSystem | None = None,
) -> Handles:
    """Adds the scenario's Fig. 4 into `builder` (which may hold systems of
    the caller's) and returns its Handles; handles.ports names the signals
    a caller may log, connect or export (make_diagram exports them all).

    The start is set apart: a context of the built diagram has the platform
    at the world origin; set_settled_state (or settled_context) puts it at
    rest on its cables, as every run starts. `law` replaces the
    VisualServoLaw by a system of the caller's (add_servo_loop). With a
    Meshcat, the run is drawn there; with an out_dir, a rendered camera's
    frames are saved there as an annotated video and a contact sheet."""
    scenario.validate()
    models = models or make_models(scenario)
    lengths0 = initial_lengths(scenario, models.true_robot)
    s_star = desired_features(scenario)
    # The robot, the camera and the controller, in the order of Fig. 4.
    robot = add_cable_robot(
        builder,
        models.true_robot,
        lengths0,
        sensor_period=scenario.tension_period,
        seed=scenario.seed,
        ideal=scenario.ideal,
        faults=scenario.faults,
        room_period=scenario.control_period,
    )
    camera = add_camera(
        builder,
        scenario,
        models,
        robot.plant.X_WP_output,
        out_dir=out_dir,
        V_WP_W=robot.plant.V_WP_W_output,
    )
    servo = add_servo_loop(
        builder, scenario, models, camera.feature_extraction, s_desired=s_star, law=law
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
    # At a rate the controller's events do not make, a log without events.
    loggers = add_loggers(
        builder,
        {k: ports[k] for k in LOGGED_SIGNALS if k in ports},
        scenario.log_period,
        dense=robot_dense_spec(robot, tension.command_output),
        event_period=scenario.control_period,
    )
    if meshcat is not None:
        add_visualization(
            builder, meshcat, scenario, models, robot, servo.X_WP_hat_output
        )
    return Handles(
        plant=robot.plant,
        winches=robot.winches,
        sensors=robot.sensors,
        feature_extraction=camera.feature_extraction,
        law=servo.law,
        estimator=servo.estimator,
        tca=tension.tca,
        loggers=loggers,
        models=models,
        s_desired=s_star,
        initial_lengths=lengths0,
        faults=fault_systems(robot, camera),
        camera_video=camera.video,
        tda=tension.tda,
        tda_correction=tension.tda_correction,
        scenario=scenario,
        ports=ports,
        adjoint=servo.adjoint,
        jacobian=servo.jacobian,
    )


def make_diagram(
    scenario: Scenario,
    models: Models | None = None,
    meshcat=None,
    out_dir=None,
    *,
    law: LeafSystem | None = None,
):
    """Builds Fig. 4 from a scenario (add_closed_loop), every signal of
    handles.ports exported under its name. Returns (diagram, Handles)."""
    builder = DiagramBuilder()
    handles = add_closed_loop(builder, scenario, models, meshcat, out_dir, law=law)
    export_outputs(builder, handles.ports)
    diagram = builder.Build()
    diagram.set_name(f"Fig4_{scenario.experiment}")
    return diagram, handles


# The signals of Fig. 4 a user reads: name -> (what, unit). make_diagram
# exports them all; LOGGED_SIGNALS go to signals.npz.
SIGNALS = {
    "X_WP": ("the platform's pose in W (RigidTransform)", "m"),
    "V_WP_W": ("the platform's spatial velocity [ω; v] in W", "rad/s, m/s"),
    "state": ("the plant state [q_WP (w, x, y, z); p_WP; ω_WP_W; v_WP_W]", "SI"),
    "tension_true": ("the cable tensions τ at the anchor points B_i", "N"),
    "tension_winch": ("the tensions at the winch's end (heavy cables)", "N"),
    "interference": ("the clearances of the room's pairs (RoomMonitor)", "m"),
    "tension_measured": ("the readings the controller gets (faults in)", "N"),
    "cable_length": ("the unstretched cable lengths l of the winches", "m"),
    "cable_velocity": ("the winches' cable velocities l̇", "m/s"),
    "cable_velocity_command": ("the winch command (VS + correction)", "m/s"),
    "cable_velocity_vs": ("the VS part of the command, J(X̂_WP) V_P_P", "m/s"),
    "cable_velocity_tca": ("the tension management's correction δl̇", "m/s"),
    "tension_desired": ("the TDA's tensions τ_d (tension_management tda)", "N"),
    "X_CT": ("the tag's pose in the camera, measured (RigidTransform)", "m"),
    "features": ("s = [p_CdC; x_o; y_o; θu_z] (eq. 2)", "m, 1, 1, rad"),
    "depth": ("Z, the tag centre's depth in C", "m"),
    "theta_u_CdC": ("θu of R_CdC", "rad"),
    "image_point": ("the tag centre (x_o, y_o), normalised", "1"),
    "target_visible": ("1 if the tag was detected, else 0", "1"),
    "V_C_C": ("the VS law's camera twist [ω; v] in C", "rad/s, m/s"),
    "V_P_P": ("the platform twist [ω; v] in P (Adjoint of V_C_C)", "rad/s, m/s"),
    "X_WP_hat": ("the pose estimate X̂_WP (RigidTransform)", "m"),
    "p_WP_hat": ("the estimate's position", "m"),
    "quat_WP_hat": ("the estimate's quaternion (w, x, y, z)", "1"),
}


# The features of the IBVS and PBVS laws: exported and logged beside SIGNALS
# only where servo.law is that law.
LAW_SIGNALS = {
    "features_ibvs": ("ibvs: the 4 corners' [x_i, y_i], normalised", "1"),
    "corner_depths": ("ibvs: the 4 corners' depths in C (the PnP pose)", "m"),
    "features_pbvs": ("pbvs: [p_CdC; θu_CdC], the goal s* = 0", "m, rad"),
}


# The signals of signals.npz, in the order they are logged.
LOGGED_SIGNALS = (
    "cable_length",
    "cable_velocity",
    "cable_velocity_vs",
    "cable_velocity_tca",
    "tension_true",
    "tension_winch",
    "tension_measured",
    "state",
    "p_WP_hat",
    "quat_WP_hat",
    "features",
    "depth",
    "theta_u_CdC",
    "image_point",
    "target_visible",
    "tension_desired",
    "features_ibvs",
    "corner_depths",
    "features_pbvs",
    "interference",
)


def signal_ports(
    robot: CableRobot,
    camera: CameraParts,
    servo: ServoLoop,
    tension: TensionManagement,
) -> dict:
    """The output ports of the SIGNALS, by name, from the parts of Fig. 4
    (tension_desired only with a TDA, the features of the IBVS or PBVS law
    only with that law)."""
    plant, features = robot.plant, camera.feature_extraction
    ports = {
        "X_WP": plant.X_WP_output,
        "V_WP_W": plant.V_WP_W_output,
        "state": plant.state_output,
        "tension_true": plant.tension_output,
        "tension_measured": robot.tension_measured_output,
        "cable_length": robot.winches.cable_length_output,
        "cable_velocity": robot.winches.cable_velocity_output,
        "cable_velocity_command": tension.command_output,
        "cable_velocity_vs": servo.cable_velocity_output,
        "cable_velocity_tca": tension.correction_output,
        "X_CT": features.X_CT_output,
        "features": features.features_output,
        "depth": features.depth_output,
        "theta_u_CdC": features.theta_u_output,
        "image_point": features.image_point_output,
        "target_visible": features.visible_output,
        "V_C_C": servo.law.GetOutputPort("V_C_C"),
        "V_P_P": servo.adjoint.V_P_P_output,
        "X_WP_hat": servo.X_WP_hat_output,
        "p_WP_hat": servo.estimator.p_WP_hat_output,
        "quat_WP_hat": servo.estimator.quat_WP_hat_output,
    }
    if tension.tda is not None:
        ports["tension_desired"] = tension.tda.tension_desired_output
    # Only where they tell something: a heavy cable's two ends differ, and
    # the paper's robot keeps E1-E6's signals as they were.
    if plant.robot.has_sag:
        ports["tension_winch"] = plant.tension_winch_output
    if robot.room is not None and not plant.robot.is_ideal:
        ports["interference"] = robot.room.interference_output
    for name in LAW_SIGNALS:
        if features.HasOutputPort(name):
            ports[name] = features.GetOutputPort(name)
    return ports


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
