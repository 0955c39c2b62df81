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
stability.stability_batch. Speed (issue 6): Π is computed after the run from
the logs in one vectorised pass — it feeds nothing in the loop, and the
online monitor cost ~13% of the E4 loop. StabilityMonitor, the online form,
is for the tracking runs (tracking.py), whose failure rule reads Π during
the run.
"""

import dataclasses
import math
import time
import traceback

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput

from cdpr_drake.camera import GeometricCamera, add_rendered_camera
from cdpr_drake.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
    _rotation_rows_from_theta_u,
    adjoint_matrix,
)
from cdpr_drake.faults import (
    CAMERA_KINDS,
    SENSOR_KINDS,
    WINCH_KINDS,
    CableBreak,
    CameraFaults,
    SensorFaults,
    WinchFaults,
)
from cdpr_drake.feature_extraction import FeatureExtraction
from cdpr_drake.features import (
    _features,
    _interaction_matrix_inverse_scalar,
    _interaction_matrix_scalar,
    _theta_u_rows,
    features_from_pose,
)
from cdpr_drake.kinematics import (
    GRAVITY_W,
    _jacobian_scalar,
    pretensioned_lengths,
    unstretched_lengths,
)
from cdpr_drake.leaf_system import DiscreteLeafSystem
from cdpr_drake.plant import CablePlant
from cdpr_drake.robot import Robot
from cdpr_drake.runlog import (
    RunDirectory,
    advance,
    interrupt_reason,
    interrupt_signal,
    signals_ignored,
    sigterm_interrupts,
)
from cdpr_drake.scenario import Models, Scenario, make_models
from cdpr_drake.sensors import TensionSensors
from cdpr_drake.stability import (
    stability_batch,
    stability_matrix_from_inverses,
    stability_min_eig,
)
from cdpr_drake.tca import TensionCorrection
from cdpr_drake.tda import (
    TdaLengthCorrection,
    TensionDistribution,
    tension_distribution,
)
from cdpr_drake.winches import Winches, add_cable_length_feed


class StabilityMonitor(DiscreteLeafSystem):
    """The stability criterion of eq. 10, evaluated online: the tracking
    runs' (tracking.py), whose failure rule reads Π during the run. The
    E-type runs compute the same quantities after the run from their logs
    (stability.stability_batch, in logged_signals): it feeds nothing in
    their loop, and this block cost ~13% of the E4 loop (issue 6).

    Input ports:
      X_WP (RigidTransform): true platform pose (plant).
      X_WP_hat (RigidTransform): estimated pose (PoseEstimator).
      features (6), depth (1), theta_u_CdC (3): measured features.
      tension_measured (m): measured tensions, for the taut mask.
      X_WT (RigidTransform): the tag's pose, only with moving_tag=True (the
        tracking experiment); otherwise the scenario's fixed camera.X_WT.
    Output port:
      stability (2): [smallest eigenvalue of the symmetric part of Π,
        number of cables with measured tension ≥ τ_t].

    Π = L_s A_d⁻¹ A⁺ Â Â_d L̂_s⁻¹ with the true L_s, A_d, A (true features from
    the true camera pose, true mount, true robot) and the estimated ones
    (measured features, nominal mount, nominal robot at X̂_WP); rows of cables
    below τ_t are removed from A and Â (paper Sec. III). Computed only when
    evaluated.
    """

    def __init__(self, models: Models, scenario: Scenario, moving_tag: bool = False):
        super().__init__()
        self._models = models
        self._X_WT = scenario.camera.X_WT_transform()
        self._X_CdT = scenario.camera.X_CdT_transform()
        self._A_d = adjoint_matrix(models.true_X_PC)
        self._A_d_hat = adjoint_matrix(models.nominal_X_PC)
        # Constants of every evaluation, computed once (issue 6).
        self._A_d_inv = np.linalg.inv(self._A_d)
        self._X_CP = models.true_X_PC.inverse()
        self._tau_t = scenario.tca.tau_threshold_N
        m = models.true_robot.num_cables
        rt = AbstractValue.Make(RigidTransform())
        self.X_WP_input = self.DeclareAbstractInputPort("X_WP", rt)
        self.X_WP_hat_input = self.DeclareAbstractInputPort("X_WP_hat", rt.Clone())
        self.features_input = self.DeclareVectorInputPort("features", 6)
        self.depth_input = self.DeclareVectorInputPort("depth", 1)
        self.theta_u_CdC_input = self.DeclareVectorInputPort("theta_u_CdC", 3)
        self.tension_measured_input = self.DeclareVectorInputPort("tension_measured", m)
        self.X_WT_input = None
        if moving_tag:
            self.X_WT_input = self.DeclareAbstractInputPort("X_WT", rt.Clone())
        self.stability_output = self.DeclareVectorOutputPort("stability", 2, self._calc)

    def criterion(
        self, X_WP, X_WP_hat, s, Z, tu, tau_m, X_WT=None
    ) -> tuple[float, int]:
        X_WT = self._X_WT if X_WT is None else X_WT
        X_CT = self._X_CP @ X_WP.inverse() @ X_WT
        # Speed (issue 6), the same Π: L_s from R_CdC and its θu as
        # features_from_pose has them (not R rebuilt from θu and θu again from
        # R), L̂_s⁻¹ in closed form instead of a 6×6 inversion, A_d⁻¹ computed
        # once, and the scalar forms of L_s, L̂_s⁻¹, exp([θu]×) and A. These
        # agree with the numpy forms of the control path to ~1e-16, not bit
        # for bit, which is noise for a logged criterion (it feeds nothing).
        s_true, Z_true, _, R_CdC, tu_true = _features(X_CT, self._X_CdT)
        L_s = _interaction_matrix_scalar(R_CdC, tu_true, s_true[3], s_true[4], Z_true)
        R_hat = _rotation_rows_from_theta_u(*(float(c) for c in tu))
        L_s_hat_inv = _interaction_matrix_inverse_scalar(
            R_hat, _theta_u_rows(R_hat), float(s[3]), float(s[4]), float(Z)
        )
        A = _jacobian_scalar(self._models.true_robot, X_WP)
        A_hat = _jacobian_scalar(self._models.nominal_robot, X_WP_hat)
        taut = np.asarray(tau_m) >= self._tau_t
        Pi = stability_matrix_from_inverses(
            L_s, self._A_d_inv, A, A_hat, self._A_d_hat, L_s_hat_inv, taut
        )
        return stability_min_eig(Pi), int(taut.sum())

    def _calc(self, context, output):
        min_eig, n_taut = self.criterion(
            self.X_WP_input.Eval(context),
            self.X_WP_hat_input.Eval(context),
            self.features_input.Eval(context),
            self.depth_input.Eval(context)[0],
            self.theta_u_CdC_input.Eval(context),
            self.tension_measured_input.Eval(context),
            None if self.X_WT_input is None else self.X_WT_input.Eval(context),
        )
        output.SetAtIndex(0, min_eig)  # SetAtIndex: cheaper than from a list
        output.SetAtIndex(1, float(n_taut))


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
        from cdpr_drake.errors import ConfigError

        raise ConfigError(
            f"initial_pose: the true robot (model errors of seed {scenario.seed}) "
            f"cannot hold the platform there with every tension ≥ "
            f"{scenario.pretension_min_N} N"
        ) from None
    for c in scenario.slack_cables:
        if not 1 <= c <= robot.num_cables:
            from cdpr_drake.errors import ConfigError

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
    true_camera.X_PC = _pose_config(models.true_X_PC)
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
            from cdpr_drake.visualizer import add_camera_video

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
        from cdpr_drake.visualizer import add_visualizer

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


def _pose_config(X: RigidTransform):
    from cdpr_drake.camera import PoseConfig
    from cdpr_drake.kinematics import xyz_rxyz_deg_from_pose

    xyz, rxyz = xyz_rxyz_deg_from_pose(X)
    return PoseConfig(xyz=xyz.tolist(), rxyz_deg=rxyz.tolist())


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


class FailureChecks:
    """The failures every closed-loop run watches for, shared by the E-type
    runs and the tracking runs: a state that is not finite, a platform faster
    than `max_speed` (unstable), a tension above `max_tension`, and the target
    out of sight for longer than `lost_timeout`. `check` returns the one
    sentence for meta.json, or None."""

    def __init__(self, max_speed: float, max_tension: float, lost_timeout: float):
        self.max_speed = max_speed
        self.max_tension = max_tension
        self.lost_timeout = lost_timeout
        self.lost_since = None

    def check(self, t: float, x, tau, visible: bool) -> str | None:
        x = np.asarray(x, dtype=float)
        if not np.isfinite(x).all():
            return "the platform state is not finite"
        v = x[10:13]
        speed = math.sqrt(float(v @ v))  # np.linalg.norm, without its overhead
        if speed > self.max_speed:
            return (
                f"the platform is unstable: it moved at {speed:.2f} m/s at t = "
                f"{t:.2f} s, above end.max_speed_m_per_s = {self.max_speed:g}"
            )
        if np.max(tau) > self.max_tension:
            i = int(np.argmax(tau))
            return (
                f"tension limit: C{i + 1} reached {tau[i]:.1f} N at t = {t:.2f} s, "
                f"above the cable's limit of {self.max_tension:g} N"
            )
        if visible:
            self.lost_since = None
            return None
        self.lost_since = t if self.lost_since is None else self.lost_since
        if t - self.lost_since > self.lost_timeout:
            return (
                f"target out of view: the tag was out of sight for more than "
                f"{self.lost_timeout:g} s (since t = {self.lost_since:.2f} s)"
            )
        return None


class _Ending:
    """The Simulator monitor that ends a run: converged, or failed. Checks
    once per control period (it is called after every integrator step)."""

    def __init__(self, scenario: Scenario, handles: Handles, diagram):
        self.scenario = scenario
        self.h = handles
        self.diagram = diagram
        self.next_check = 0.0
        self.checks = FailureChecks(
            scenario.end.max_speed_m_per_s,
            handles.models.true_robot.max_tension,
            scenario.end.target_lost_timeout_s,
        )
        self.converged_since = None
        self.converged_at = None
        self.failure = None
        self.stopped_converged = False

    def __call__(self, root_context):
        t = root_context.get_time()
        if t < self.next_check:
            return EventStatus.DidNothing()
        self.next_check = t + self.scenario.control_period
        h, end = self.h, self.scenario.end
        plant_context = h.plant.GetMyContextFromRoot(root_context)
        x = plant_context.get_continuous_state_vector().CopyToVector()
        tau = h.plant.tension_output.Eval(plant_context)
        fe_context = h.feature_extraction.GetMyContextFromRoot(root_context)
        visible = h.feature_extraction.visible_output.Eval(fe_context)[0] > 0.5
        failure = self.checks.check(t, x, tau, visible)
        if failure:
            return self._fail(failure)
        e = h.feature_extraction.features_output.Eval(fe_context) - h.s_desired
        if visible and np.linalg.norm(e) < end.converged_tolerance:
            if self.converged_since is None:
                self.converged_since = t
            if (
                self.converged_at is None
                and t - self.converged_since >= end.converged_hold_s
            ):
                self.converged_at = self.converged_since
                if end.stop_when_converged:
                    self.stopped_converged = True
                    return EventStatus.ReachedTermination(self.diagram, "converged")
        else:
            self.converged_since = None
            self.converged_at = None
        return EventStatus.DidNothing()

    def _fail(self, message):
        self.failure = message
        return EventStatus.Failed(self.diagram, message)


def stability_signals(models: Models, scenario: Scenario, signals: dict, **kw):
    """(min_eig (N,), n_taut (N,)) of Π at every logged sample:
    stability.stability_batch with the scenario's camera and τ_t."""
    camera = scenario.camera
    return stability_batch(
        models.true_robot,
        models.nominal_robot,
        models.true_X_PC,
        models.nominal_X_PC,
        camera.X_WT_transform(),
        camera.X_CdT_transform(),
        scenario.tca.tau_threshold_N,
        signals,
        **kw,
    )


def logged_signals(handles: Handles, root_context, s_desired) -> dict:
    """The signals of signals.npz from the loggers. stability_min_eig and
    n_taut (eq. 10, as StabilityMonitor) are computed here from the logged
    poses, features and readings, in one vectorised pass
    (stability.stability_batch). Speed (issue 6): Π is computed after the run
    from the logs in one vectorised pass — it feeds nothing in the loop, and
    the online monitor cost ~13% of the E4 loop."""
    from cdpr_drake.plant_demo import state_signals

    logs = {k: v.FindLog(root_context) for k, v in handles.loggers.items()}
    state = logs.pop("state")
    signals = state_signals(state.sample_times(), state.data().T)
    n = len(signals["t"])
    for name, log in logs.items():
        signals[name] = log.data().T[:n]
    signals["target_visible"] = signals["target_visible"][:, 0] > 0.5
    signals["depth"] = signals["depth"][:, 0]
    signals["stability_min_eig"], signals["n_taut"] = stability_signals(
        handles.models, handles.scenario, signals
    )
    signals["features_desired"] = np.asarray(s_desired)
    return signals


def simulate(scenario: Scenario, meshcat=None, label=None, models=None, out_dir=None):
    """Builds and simulates a scenario; returns (signals, outcome dict, Handles).

    Every way out of the simulation loop keeps the signals logged so far:
    Ctrl-C (or SIGTERM inside `run`) gives status "interrupted", a monitor
    failure or an exception from a block gives "failed" with the reason (and
    the exception's type and traceback in outcome["error"]).
    """
    diagram, h = make_diagram(scenario, models=models, meshcat=meshcat, out_dir=out_dir)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    x0 = settled_state(scenario, h.models.true_robot, h.initial_lengths)
    h.plant.GetMyMutableContextFromRoot(root).SetContinuousState(x0)
    ending = _Ending(scenario, h, diagram)
    simulator.set_monitor(ending)
    status, failure, wall, extra = "ok", None, 0.0, {}
    if meshcat is not None and scenario.record:
        from cdpr_drake.visualizer import start_recording

        start_recording(meshcat)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        wall = advance(simulator, scenario.duration_s, label or scenario.experiment)
    except KeyboardInterrupt as e:
        status, extra["signal"] = "interrupted", interrupt_signal(e)
        failure = interrupt_reason(extra["signal"])
    except Exception as e:  # a failed run keeps its logs, whatever failed
        status = "failed"
        failure = ending.failure or " ".join(str(e).split()) or type(e).__name__
        if ending.failure is None:
            extra["error"] = traceback.format_exc()
    wall = wall or (time.perf_counter() - start)
    with signals_ignored():
        signals = logged_signals(h, root, h.s_desired)
        if h.camera_video is not None:
            extra["camera_video"] = {
                k: str(v) for k, v in h.camera_video.finish().items()
            }
    outcome = {
        "status": status,
        "failure": failure,
        "sim_time_s": root.get_time(),
        "wall_time_s": wall,
        "real_time_factor": root.get_time() / wall if wall > 0 else None,
        "converged": ending.converged_at is not None,
        "time_to_converge_s": ending.converged_at,
        "num_derivative_evaluations": (
            simulator.get_integrator().get_num_derivative_evaluations()
        ),
        **extra,
    }
    return signals, outcome, h


def run(scenario: Scenario, out, meshcat=None) -> RunDirectory:
    """Simulates a scenario and writes its run directory.

    Bad input is refused (ConfigError) before the directory is made. Then
    meta.json says "running" until the run ends, and on every way out it is
    rewritten with the status ("ok", "failed", "interrupted") and the
    signals logged so far are written beside it. SIGTERM is handled as
    Ctrl-C while the run lasts (meta["signal"] says which); the final writes
    ignore both, so a second Ctrl-C cannot leave a run "running".
    """
    scenario.validate()
    models = make_models(scenario)
    run_dir = RunDirectory(out, scenario.experiment, scenario.to_dict(), scenario.seed)
    with sigterm_interrupts():
        _run_into(run_dir, scenario, models, meshcat)
    return run_dir


def _run_into(run_dir: RunDirectory, scenario: Scenario, models, meshcat) -> None:
    try:
        run_dir.meta.update(
            **models.to_meta(),
            gravity=GRAVITY_W.tolist(),
            model_error_samples={
                k: np.asarray(v).tolist() for k, v in models.samples.items()
            },
        )
        run_dir.write_meta()
        signals, outcome, _ = simulate(
            scenario, meshcat=meshcat, models=models, out_dir=run_dir.path
        )
    except BaseException as e:
        # Before or outside the simulation loop: nothing was logged yet.
        with signals_ignored():
            if isinstance(e, KeyboardInterrupt):
                run_dir.finish(
                    "interrupted",
                    " ".join(str(e).split()) or "interrupted before the simulation",
                    signal=interrupt_signal(e),
                )
            else:
                run_dir.finish(
                    "failed",
                    " ".join(str(e).split()) or type(e).__name__,
                    error=traceback.format_exc(),
                )
        raise
    with signals_ignored():
        run_dir.write_signals(signals)
        if meshcat is not None and scenario.record:
            from cdpr_drake.visualizer import write_recording

            write_recording(meshcat, run_dir.path / "recording.html")
        status = outcome.pop("status")
        failure = outcome.pop("failure")
        run_dir.finish(status, failure, **outcome)
