"""The parts that Fig. 4, the tracking diagram and the plant demo are made of.

A part is a function that takes a DiagramBuilder, adds a few systems under
the names they have in the paper's Fig. 4, connects them among themselves,
and returns what it made: a small dataclass of the systems and of the ports
it left for the caller to connect (as Drake's hardware_sim.py does with
`_ApplyDriverConfigsSim` and `MakeHardwareStation`). A caller can put the
parts into a builder of its own, connect them otherwise, log any of their
ports, or put its own system in the place of one of them.

    add_cable_robot          CablePlant, Winches, TensionSensors (+ their faults)
    add_camera               the geometric or the rendered camera, its faults,
                             FeatureExtraction (+ the rendered camera's video)
    add_feature_extraction   the camera faults and FeatureExtraction behind any
                             camera's corners or image
    add_servo_loop           the servo law of servo.law (VisualServoLaw,
                             IbvsLaw or PbvsLaw, named "VisualServoLaw"),
                             Adjoint, CableJacobian, PoseEstimator
    add_tension_management   the TCA, or the TDA and its length correction,
                             and the adder of their δl̇ to the VS command
    insert_faults            one place's fault system between two blocks,
                             only when the scenario has a fault there
    add_visualization        the CdprVisualizer of the run in a Meshcat
    add_loggers              the named ports into one VectorLogSink, or into
                             a DenseLog (dense_log.py) at a rate the
                             diagram's events do not make
    robot_dense_spec         how a DenseLog computes the cable robot's
                             continuous signals (state, lengths, tensions)
    attach_loggers           a Simulator of one's own feeds the DenseLogs
    export_outputs           the named ports as the diagram's output ports

The parts take the scenario's values; none reads a module global.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import DiagramBuilder, InputPort, LeafSystem, OutputPort
from pydrake.systems.primitives import (
    Adder,
    LogVectorOutput,
    Multiplexer,
    VectorLogSink,
)

from cdpr_drake.assembly.dense_log import DenseLog, DenseSpec, add_dense_log
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, pose_config
from cdpr_drake.model.faults import CAMERA_KINDS, SENSOR_KINDS, WINCH_KINDS
from cdpr_drake.model.features import corner_features
from cdpr_drake.model.robot import Robot
from cdpr_drake.model.scenario import Models, Scenario
from cdpr_drake.systems.camera import GeometricCamera, add_rendered_camera
from cdpr_drake.systems.control import (
    Adjoint,
    CableJacobian,
    IbvsLaw,
    PbvsLaw,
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
from cdpr_drake.systems.room import RoomMonitor
from cdpr_drake.systems.sensors import TensionSensors
from cdpr_drake.systems.tca import TensionCorrection
from cdpr_drake.systems.tda import TdaLengthCorrection, TensionDistribution
from cdpr_drake.systems.visualizer import (
    CameraVideo,
    CdprVisualizer,
    add_camera_video,
    add_visualizer,
)
from cdpr_drake.systems.winches import Winches, add_cable_length_feed

# --- faults ------------------------------------------------------------------

# Each place's fault system: its name and the fault kinds it applies. Its
# i-th input and output ports carry the same signal, so it fits in a wire.
FAULT_PLACES = {
    "camera": ("CameraFaults", CAMERA_KINDS),
    "sensor": ("SensorFaults", SENSOR_KINDS),
    "winch": ("WinchFaults", WINCH_KINDS),
    "cable": ("CableBreak", ("cable_break",)),
}


def insert_faults(
    builder: DiagramBuilder,
    place: str,
    faults,
    *ports: OutputPort | InputPort,
    camera: CameraConfig | None = None,
    seed: int = 0,
):
    """Inserts the fault system of one place, if `faults` (a scenario's
    FaultConfig list) has a fault of that place: after `ports` when they are
    output ports, before them when they are input ports.

        place     ports, in this order               system added
        "camera"  corners_px, visible; or rgb_image  CameraFaults (period and
                                                     image size of `camera`,
                                                     frame drops from `seed`)
        "sensor"  tension_measured                   SensorFaults
        "winch"   cable_velocity_command             WinchFaults
        "cable"   cable_length                       CableBreak

    Returns (ports, system): the ports to use instead of the given ones (the
    fault system's outputs, or its inputs) and the system; the given ports
    and None when there is no fault of that place, so that a scenario
    without faults builds the diagram it would without this call.
    """
    name, kinds = FAULT_PLACES[place]
    if not {f.kind for f in faults} & set(kinds):
        return ports, None
    m = ports[0].size()
    if place == "camera":
        k = camera.intrinsics
        source = "image" if len(ports) == 1 else "corners"
        system = CameraFaults(
            camera.period_s, faults, seed, source=source, size=(k.width, k.height)
        )
    elif place == "sensor":
        system = SensorFaults(m, faults)
    elif place == "winch":
        system = WinchFaults(m, faults)
    else:
        system = CableBreak(m, faults)
    system = builder.AddNamedSystem(name, system)
    out = []
    for i, port in enumerate(ports):
        if isinstance(port, InputPort):
            builder.Connect(system.get_output_port(i), port)
            out.append(system.get_input_port(i))
        else:
            builder.Connect(port, system.get_input_port(i))
            out.append(system.get_output_port(i))
    return tuple(out), system


# --- the cable robot -----------------------------------------------------------


@dataclasses.dataclass
class CableRobot:
    """What add_cable_robot added, and where a controller plugs in."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    # The command's way in: the winches', or their faults' with winch faults.
    cable_velocity_command_input: InputPort
    # The readings a controller gets: after the sensor faults, if any.
    tension_measured_output: OutputPort
    # The fault systems added, by place ("sensor", "winch", "cable").
    faults: dict
    # The room's checks (floor, frame, interference), if asked for.
    room: RoomMonitor | None = None


def add_cable_robot(
    builder: DiagramBuilder,
    robot: Robot,
    initial_lengths,
    *,
    sensor_period: float,
    seed: int = 0,
    ideal: bool = False,
    faults=(),
    room_period: float | None = None,
) -> CableRobot:
    """Adds the robot of Fig. 4: "CablePlant" (the platform on its cables),
    "Winches" (starting at `initial_lengths`) feeding it the cable lengths,
    and "TensionSensors" (sampling every `sensor_period`, noise and bias
    drawn from `seed`, none if `ideal`) reading its tensions. The sensor,
    winch and cable-break faults of `faults` go between these blocks.

    Returns a CableRobot. Left for the caller: the command input
    (cable_velocity_command_input, m/s) and the measured tensions
    (tension_measured_output, N)."""
    plant = builder.AddNamedSystem("CablePlant", CablePlant(robot))
    winches = builder.AddNamedSystem(
        "Winches", Winches.from_robot(robot, initial_lengths=initial_lengths)
    )
    sensors = builder.AddNamedSystem(
        "TensionSensors",
        TensionSensors.from_robot(robot, period=sensor_period, seed=seed, ideal=ideal),
    )
    # The sensors read the tension at their end of the cable (near B_i, or at
    # the winch: robot.tension_sensor.location).
    builder.Connect(plant.tension_sensed_output, sensors.tension_true_input)
    inserted = {}
    (tension_measured,), inserted["sensor"] = insert_faults(
        builder, "sensor", faults, sensors.tension_measured_output
    )
    (command,), inserted["winch"] = insert_faults(
        builder, "winch", faults, winches.cable_velocity_command_input
    )
    (lengths,), inserted["cable"] = insert_faults(
        builder, "cable", faults, add_cable_length_feed(builder, winches)
    )
    builder.Connect(lengths, plant.cable_length_input)
    room = None
    if room_period is not None:
        # The paper's robot logs no clearances (closed_loop.signal_ports):
        # its checks are the floor and the frame, the costly pairs skipped.
        room = builder.AddNamedSystem(
            "RoomMonitor",
            RoomMonitor(robot, room_period, interference=not robot.is_ideal),
        )
        builder.Connect(plant.X_WP_output, room.X_WP_input)
    return CableRobot(
        plant=plant,
        winches=winches,
        sensors=sensors,
        cable_velocity_command_input=command,
        tension_measured_output=tension_measured,
        faults={k: v for k, v in inserted.items() if v is not None},
        room=room,
    )


# --- the camera ----------------------------------------------------------------


def camera_configs(scenario: Scenario, models: Models):
    """(true, nominal) CameraConfig at the control period: the true one at
    the true mount (no pixel noise if the scenario is ideal) makes the
    images, the nominal one (the nominal mount) reads them."""
    T = scenario.control_period
    true_camera = dataclasses.replace(scenario.camera, period_s=T)
    true_camera.X_PC = pose_config(models.true_X_PC)
    if scenario.ideal:
        true_camera.pixel_noise_std_px = 0.0
    nominal_camera = dataclasses.replace(scenario.camera, period_s=T)
    return true_camera, nominal_camera


@dataclasses.dataclass
class CameraParts:
    """What add_camera (or add_feature_extraction) added."""

    feature_extraction: FeatureExtraction
    # The corners camera ("Camera"); None for the rendered camera, whose
    # systems add_rendered_camera names.
    camera: LeafSystem | None = None
    # The CameraFaults inserted before FeatureExtraction, if any.
    faults: CameraFaults | None = None
    # The rendered image FeatureExtraction reads (after the faults).
    image: OutputPort | None = None
    # The rendered camera's annotated video, when given an out_dir.
    video: CameraVideo | None = None


def add_feature_extraction(
    builder: DiagramBuilder,
    scenario: Scenario,
    models: Models,
    *image_ports: OutputPort,
) -> CameraParts:
    """Adds the scenario's camera faults (if any) and a FeatureExtraction
    ("FeatureExtraction") behind a camera's output ports: (corners_px,
    visible) of a corners camera, or (rgb_image,) of a rendered one. It reads
    them with the nominal camera, latency/2 after each frame (the Timing of
    closed_loop.py), and adds the features of the scenario's servo.law.

    Returns CameraParts (camera None). Left for the caller: every output of
    the FeatureExtraction (features, depth, theta_u_CdC, image_point,
    visible, X_CT; features_ibvs and corner_depths with servo.law "ibvs",
    features_pbvs with "pbvs")."""
    true_camera, nominal_camera = camera_configs(scenario, models)
    ports, faults = insert_faults(
        builder,
        "camera",
        scenario.faults,
        *image_ports,
        camera=true_camera,
        seed=scenario.seed,
    )
    source = "image" if len(ports) == 1 else "corners"
    features = builder.AddNamedSystem(
        "FeatureExtraction",
        FeatureExtraction(
            nominal_camera,
            source=source,
            offset=scenario.latency_s / 2,
            law=scenario.servo.law,
        ),
    )
    if source == "image":
        builder.Connect(ports[0], features.rgb_image_input)
    else:
        builder.Connect(ports[0], features.corners_input)
        builder.Connect(ports[1], features.corners_visible_input)
    return CameraParts(
        feature_extraction=features,
        faults=faults,
        image=ports[0] if source == "image" else None,
    )


def add_camera(
    builder: DiagramBuilder,
    scenario: Scenario,
    models: Models,
    X_WP: OutputPort,
    *,
    out_dir=None,
    V_WP_W: OutputPort | None = None,
) -> CameraParts:
    """Adds the scenario's camera on the platform of pose X_WP, its faults
    and the FeatureExtraction (add_feature_extraction). camera.mode
    "geometric": a GeometricCamera ("Camera") that projects the tag's
    corners; "rendered": the rendered camera of add_rendered_camera, and with
    an out_dir its annotated video (out_dir/camera.mp4 and a contact sheet).

    Returns CameraParts. Left for the caller: the FeatureExtraction's
    outputs."""
    true_camera, nominal_camera = camera_configs(scenario, models)
    if true_camera.mode == "rendered":
        parts = add_feature_extraction(
            builder, scenario, models, add_rendered_camera(builder, X_WP, true_camera)
        )
        if out_dir is not None:
            features = parts.feature_extraction
            parts.video = add_camera_video(
                builder,
                nominal_camera,
                parts.image,
                features.X_CT_output,
                features.visible_output,
                out_dir,
                offset=scenario.latency_s / 2,
            )
        return parts
    camera = builder.AddNamedSystem(
        "Camera", GeometricCamera(true_camera, lens=models.true_camera_lens)
    )
    builder.Connect(X_WP, camera.X_WP_input)
    if camera.V_WP_W_input is not None:  # latency jitter: the twist too
        builder.Connect(V_WP_W, camera.V_WP_W_input)
    parts = add_feature_extraction(
        builder, scenario, models, camera.corners_output, camera.visible_output
    )
    parts.camera = camera
    return parts


# --- the controller ----------------------------------------------------------------

# The FeatureExtraction outputs a servo law may read, by input port name
# (features_ibvs and corner_depths only with servo.law "ibvs").
LAW_INPUTS = (
    "features",
    "depth",
    "theta_u_CdC",
    "visible",
    "X_CT",
    "features_ibvs",
    "corner_depths",
)


def make_servo_law(
    scenario: Scenario, feature_extraction: FeatureExtraction, s_desired
) -> LeafSystem:
    """The servo law of scenario.servo.law, at the control period, updating
    `latency` after each frame, with the scenario's λ or adaptive gain:

        "2.5d"  VisualServoLaw (eq. 2), s* = s_desired (6)
        "ibvs"  IbvsLaw, s* the corners of the tag at the feature
                extraction's desired pose X_CdT (features.corner_features),
                L̂ by servo.ibvs_interaction
        "pbvs"  PbvsLaw, towards the feature extraction's X_CdT
    """
    T, latency = scenario.control_period, scenario.latency_s
    gain = (T, scenario.lambda_gain)
    law = scenario.servo.law
    if law == "ibvs":
        s_star, Z_star = corner_features(
            feature_extraction.X_CdT, feature_extraction.p_TQ
        )
        return IbvsLaw(
            *gain,
            s_star,
            scenario.adaptive,
            offset=latency,
            interaction=scenario.servo.ibvs_interaction,
            depths_desired=Z_star,
        )
    if law == "pbvs":
        X_CdT = feature_extraction.X_CdT
        return PbvsLaw(*gain, X_CdT, scenario.adaptive, offset=latency)
    return VisualServoLaw(*gain, s_desired, scenario.adaptive, offset=latency)


@dataclasses.dataclass
class ServoLoop:
    """What add_servo_loop added: the servo law and what turns its camera
    twist into cable velocities and a pose estimate."""

    law: LeafSystem
    adjoint: Adjoint
    jacobian: CableJacobian
    estimator: PoseEstimator
    # J(X̂_WP) · V_P_P, m/s: the VS part of the winch command.
    cable_velocity_output: OutputPort
    # X̂_WP (abstract RigidTransform), the estimate the Jacobian uses.
    X_WP_hat_output: OutputPort


def add_servo_loop(
    builder: DiagramBuilder,
    scenario: Scenario,
    models: Models,
    feature_extraction: FeatureExtraction,
    *,
    s_desired,
    X_WP0_hat=None,
    with_correction: bool = False,
    law: LeafSystem | None = None,
) -> ServoLoop:
    """Adds the controller of Fig. 4 behind `feature_extraction`:
    "VisualServoLaw" (the law of servo.law, make_servo_law: eq. 2 with
    s* = s_desired, or IBVS, or PBVS; latency after each frame), "Adjoint"
    (the nominal camera mount), "CableJacobian" (the nominal robot) and
    "PoseEstimator" (starting at X_WP0_hat, the scenario's initial pose if
    None; with correction inputs if with_correction).

    `law` puts a system of the caller's in the place of the VisualServoLaw
    (it is given that name): the FeatureExtraction outputs named as its
    input ports (LAW_INPUTS: features, depth, theta_u_CdC, visible, X_CT,
    and features_ibvs, corner_depths where servo.law is "ibvs") are
    connected, and its output port "V_C_C" (6, the camera twist [ω; v] in
    C) drives the rest.

    Returns a ServoLoop. Left for the caller: cable_velocity_output (to the
    winches, with the tension management's correction) and, with
    with_correction, the estimator's correction inputs."""
    T, latency = scenario.control_period, scenario.latency_s
    if law is None:
        law = make_servo_law(scenario, feature_extraction, s_desired)
    elif not law.HasOutputPort("V_C_C"):
        raise ConfigError(
            "law: expected a system with an output port 'V_C_C' (the camera "
            "twist [ω; v] in C, 6)"
        )
    law = builder.AddNamedSystem("VisualServoLaw", law)
    adjoint = builder.AddNamedSystem("Adjoint", Adjoint(models.nominal_X_PC))
    jacobian = builder.AddNamedSystem(
        "CableJacobian", CableJacobian(models.nominal_robot)
    )
    if X_WP0_hat is None:
        X_WP0_hat = scenario.initial_pose.to_rigid_transform("initial_pose")
    estimator = builder.AddNamedSystem(
        "PoseEstimator",
        PoseEstimator(T, X_WP0_hat, with_correction=with_correction, offset=latency),
    )
    for name in LAW_INPUTS:
        if law.HasInputPort(name):
            if not feature_extraction.HasOutputPort(name):
                raise ConfigError(
                    f"law: its input {name!r} is a feature of another servo law "
                    f"than servo.law {scenario.servo.law!r} (set servo.law to "
                    f"the one whose features it reads)"
                )
            builder.Connect(
                feature_extraction.GetOutputPort(name), law.GetInputPort(name)
            )
    builder.Connect(law.GetOutputPort("V_C_C"), adjoint.V_C_C_input)
    builder.Connect(adjoint.V_P_P_output, jacobian.V_P_P_input)
    builder.Connect(adjoint.V_P_P_output, estimator.V_P_P_input)
    builder.Connect(estimator.X_WP_hat_output, jacobian.X_WP_hat_input)
    return ServoLoop(
        law=law,
        adjoint=adjoint,
        jacobian=jacobian,
        estimator=estimator,
        cable_velocity_output=jacobian.cable_velocity_output,
        X_WP_hat_output=estimator.X_WP_hat_output,
    )


@dataclasses.dataclass
class TensionManagement:
    """What add_tension_management added."""

    # The TCA (eq. 11); None with tension_management "tda".
    tca: TensionCorrection | None
    # With tension_management "tda": the TDA and its length correction.
    tda: TensionDistribution | None
    tda_correction: TdaLengthCorrection | None
    adder: Adder
    # δl̇, m/s: the correction added to the VS command.
    correction_output: OutputPort
    # The VS command plus δl̇, m/s: what the winches are to follow.
    command_output: OutputPort


def add_tension_management(
    builder: DiagramBuilder,
    scenario: Scenario,
    models: Models,
    *,
    tension_measured: OutputPort,
    X_WP_hat: OutputPort,
    cable_velocity_vs: OutputPort,
) -> TensionManagement:
    """Adds the scenario's tension management and the adder "VS+TCA" (or
    "VS+TDA") of its correction δl̇ to the VS command cable_velocity_vs.

    "tca" or "none": the TCA ("TensionCorrection", eq. 11, acting only with
    tension_management "tca" and tca.enabled) on the measured tensions,
    latency/2 after the sensors. "tda": "TensionDistribution" (the TDA's
    tensions τ_d at X_WP_hat, latency/4 after the sensors: the estimate of
    the period's start, as the estimator updates only at latency) and
    "TdaLengthCorrection" (δl̇ from τ_d and the measured tensions, latency/2
    after the sensors, as the TCA).

    Returns a TensionManagement. Left for the caller: command_output (to
    the winches)."""
    nominal = models.nominal_robot
    m = nominal.num_cables
    latency = scenario.latency_s
    tca = tda = tda_correction = None
    if scenario.tension_management == "tda":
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
        builder.Connect(X_WP_hat, tda.X_WP_hat_input)
        builder.Connect(tension_measured, tda_correction.tension_measured_input)
        builder.Connect(
            tda.tension_desired_output, tda_correction.tension_desired_input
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
        builder.Connect(tension_measured, tca.tension_measured_input)
        correction = tca.cable_velocity_correction_output
    adder = builder.AddNamedSystem(
        "VS+TDA" if tda is not None else "VS+TCA", Adder(2, m)
    )
    builder.Connect(cable_velocity_vs, adder.get_input_port(0))
    builder.Connect(correction, adder.get_input_port(1))
    return TensionManagement(
        tca=tca,
        tda=tda,
        tda_correction=tda_correction,
        adder=adder,
        correction_output=correction,
        command_output=adder.get_output_port(),
    )


# --- what a user reads ---------------------------------------------------------------


def fault_systems(robot: CableRobot, camera: CameraParts) -> dict:
    """The fault systems that add_cable_robot and add_camera inserted, by
    place: "camera", "sensor", "winch", "cable" (only those inserted)."""
    camera_faults = {"camera": camera.faults} if camera.faults is not None else {}
    return {**camera_faults, **robot.faults}


def add_visualization(
    builder: DiagramBuilder,
    meshcat,
    scenario: Scenario,
    models: Models,
    robot: CableRobot,
    X_WP_hat: OutputPort,
) -> CdprVisualizer:
    """Adds the "CdprVisualizer" that draws the run in `meshcat`: the true
    robot at its pose, the cables coloured by tension (slack under τ_t), the
    estimate X_WP_hat as a ghost, the tag and the camera's frustum. Returns
    it."""
    return add_visualizer(
        builder,
        meshcat,
        models.true_robot,
        robot.plant.X_WP_output,
        robot.plant.tension_output,
        X_WP_hat,
        tau_threshold=scenario.tca.tau_threshold_N,
        X_WT=scenario.camera.X_WT_transform(),
        X_PC=models.true_X_PC,
        camera_intrinsics=scenario.camera.intrinsics,
    )


class PortLog:
    """One port's rows of a shared VectorLog: what VectorLog.FindLog gives,
    for the port alone (sample_times, data, num_samples)."""

    def __init__(self, log, rows: slice):
        self._log = log
        self._rows = rows

    def num_samples(self) -> int:
        return self._log.num_samples()

    def sample_times(self) -> np.ndarray:
        return self._log.sample_times()

    def data(self) -> np.ndarray:
        """(size × num_samples) values, one column per sample."""
        return self._log.data()[self._rows]


class PortLogger:
    """The logger of one port in add_loggers: `FindLog(root_context)` gives
    its PortLog, as a VectorLogSink's FindLog gives its VectorLog."""

    def __init__(self, sink: VectorLogSink, rows: slice, name: str):
        self.sink = sink
        self.rows = rows
        self._name = name

    def get_name(self) -> str:
        return self._name

    def FindLog(self, root_context) -> PortLog:
        return PortLog(self.sink.FindLog(root_context), self.rows)


def add_loggers(
    builder: DiagramBuilder,
    ports: dict,
    period: float,
    *,
    name: str = "log",
    dense: DenseSpec | None = None,
    event_period: float | None = None,
) -> dict[str, PortLogger]:
    """Logs each vector port of `ports` (name → OutputPort) every `period`
    s: one Multiplexer ("<name>_mux") of all of them into one VectorLogSink
    ("<name>"). Returns a PortLogger ("log_<port name>") by port name, whose
    FindLog(root_context) gives the port's rows of the one log.

    With `dense` (robot_dense_spec), a period that is not a whole multiple of
    `event_period` (the controller's: its events end integrator steps
    already) is logged by a DenseLog instead, which adds no event: a
    periodic log event would end an integrator step at every sample. The
    run harness then feeds it after every step (signals.LoggedSignals).

    Speed: one sink and one periodic event instead of one per port; Drake's
    every step visits each system's events and caches, and the values are
    the same (the Multiplexer copies them)."""
    if not ports:
        return {}
    sizes = [port.size() for port in ports.values()]
    if dense is not None and not _whole_multiple(period, event_period):
        sink = add_dense_log(
            builder, ports, period, dense, name=name, grid_period=event_period
        )
    else:
        mux = builder.AddNamedSystem(f"{name}_mux", Multiplexer(sizes))
        for i, port in enumerate(ports.values()):
            builder.Connect(port, mux.get_input_port(i))
        sink = LogVectorOutput(mux.get_output_port(), builder, period)
        sink.set_name(name)
    loggers, start = {}, 0
    for port_name, size in zip(ports, sizes, strict=True):
        rows = slice(start, start + size)
        loggers[port_name] = PortLogger(sink, rows, f"log_{port_name}")
        start += size
    return loggers


def attach_loggers(loggers: dict, simulator) -> None:
    """For a Simulator of one's own (not the run harness): feeds the
    DenseLogs among add_loggers' `loggers` from the simulator's monitor
    (DenseLog.attach; call before Simulator.Initialize). Does nothing for
    logs through a VectorLogSink, which need no feeding."""
    dense = {id(v.sink): v.sink for v in loggers.values()}
    dense = [log for log in dense.values() if isinstance(log, DenseLog)]
    if len(dense) > 1:
        raise ValueError("attach_loggers: one DenseLog per Simulator monitor")
    for log in dense:
        log.attach(simulator)


def _whole_multiple(period: float, event_period: float | None) -> bool:
    if event_period is None:
        return True
    r = period / event_period
    return round(r) >= 1 and abs(r - round(r)) < 1e-9


def robot_dense_spec(robot: CableRobot, command: OutputPort) -> DenseSpec | None:
    """How a DenseLog computes the signals of add_cable_robot's robot that
    depend on the continuous state, from the plant's and the winches' states
    at each sample: "state", "cable_length", "cable_velocity" (winches with a
    velocity state), "tension_true" and "tension_winch" (by a copy of the
    plant, which keeps its own warm starts for heavy cables); and the
    derivatives of both (the winches' from `command`, the port that drives
    them, or their faults' output). None with a cable break, whose plant
    does not read the winches' lengths as they are."""
    if "cable" in robot.faults:
        return None
    plant, winches = robot.plant, robot.winches
    m = winches.num_cables
    twin = CablePlant(plant.robot, plant.gravity_W, as_built=plant.real)
    if "winch" in robot.faults:
        command = robot.faults["winch"].cable_velocity_command_output

    def lengths(rows):
        return rows.state(winches)[:, :m]

    def tensions(rows, which=0):
        pairs = zip(rows.state(plant), lengths(rows), strict=True)
        if twin.real:
            return np.array([twin.real_tensions(x, l)[which] for x, l in pairs])
        return np.array([twin.cable_tensions(x, l) for x, l in pairs])

    def plant_derivatives(rows):
        pairs = zip(rows.state(plant), lengths(rows), strict=True)
        return np.array([twin.derivatives(x, l) for x, l in pairs])

    def winch_derivatives(rows):
        return winches.derivatives_batch(rows.state(winches), rows.held("command"))

    from_state = {
        "state": (plant.state_output.size(), lambda rows: rows.state(plant)),
        "cable_length": (m, lengths),
        "tension_true": (m, tensions),
        "tension_winch": (m, lambda rows: tensions(rows, 1)),
    }
    if winches.time_constant > 0:
        from_state["cable_velocity"] = (m, lambda rows: rows.state(winches)[:, m:])
    return DenseSpec(
        from_state=from_state,
        derivatives={
            plant: (plant_derivatives, False),
            winches: (winch_derivatives, True),
        },
        inputs={"command": command},
    )


def export_outputs(builder: DiagramBuilder, ports: dict) -> None:
    """Exports each port of `ports` (name → OutputPort) as an output port
    of the diagram `builder` builds, under its name. Adds no system, so a
    diagram simulates the same with or without its exports."""
    for name, port in ports.items():
        builder.ExportOutput(port, name)
