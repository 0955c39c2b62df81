"""Scenarios: everything a closed-loop run needs, as one YAML-able dataclass
(Drake's hardware_sim pattern). Experiments E1–E6 are data, not code: they
ship as `cdpr_drake/scenarios/*.yaml` and differ only in their fields.
"""

import copy
import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.schema import (
    Deterministic,
    Gaussian,
    ToDistribution,
    Uniform,
    UniformDiscrete,
)
from pydrake.common.yaml import yaml_dump_typed, yaml_load
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from cdpr_drake.common.config import load_yaml
from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    non_negative_number,
    one_of,
    positive_number,
    random_seed,
)
from cdpr_drake.common.safe_load import read_text
from cdpr_drake.model import limits
from cdpr_drake.model.cables import homed
from cdpr_drake.model.camera import (
    CameraConfig,
    PoseConfig,
    desired_tag_pose,
    project_tag_corners,
    tag_in_view,
)
from cdpr_drake.model.control import AdaptiveGain
from cdpr_drake.model.faults import FaultConfig, validate_faults
from cdpr_drake.model.features import IBVS_INTERACTIONS, SERVO_LAWS
from cdpr_drake.model.kinematics import (
    cable_lengths,
    static_tensions,
    unstretched_lengths,
)
from cdpr_drake.model.lens import CameraLens
from cdpr_drake.model.pose import DerivedPose, pose_config
from cdpr_drake.model.robot import Robot, RobotConfig, load_robot
from cdpr_drake.model.tda import tension_distribution

# A scalar distribution, as pydrake.common.schema.DistributionVariant in C++.
Distribution = float | Deterministic | Gaussian | Uniform | UniformDiscrete


@dataclasses.dataclass
class TcaConfig:
    """The tension correction algorithm, eq. 11 (paper Sec. III, IV-A)."""

    enabled: bool = True
    rate_hz: float = 25.0
    tau_threshold_N: float = 1.0
    k_c: float = 0.04  # m / (N s)

    def validate(self, where: str = "tca") -> None:
        """Refuses a bad rate, threshold or gain, naming the field. τ_t
        against the robot's maximum tension is Scenario's check."""
        tension_loop_rate(self.rate_hz, f"{where}.rate_hz", "paper Sec. IV-A")
        finite_number(self.tau_threshold_N, f"{where}.tau_threshold_N")
        non_negative_number(self.k_c, f"{where}.k_c")


TENSION_MANAGEMENT = ("tca", "tda", "none")


# The degrees of freedom a visual servo moves: a robot needs as many cables.
SERVOED_DOF = 6


# How the initial tensions are chosen (Scenario.pretension).
PRETENSION = ("maxmin", "tda")


@dataclasses.dataclass
class TdaConfig:
    """Kraus-style tension management (cdpr_drake.model.tda), used when
    tension_management is "tda": the TDA's tensions τ_d at the estimated
    pose, τ_d ∈ [tau_lb_N, robot.max_tension], closest to tau_ref_N, and the
    length correction δl̇ = −k (τ_d − τ_m)."""

    rate_hz: float = 25.0
    tau_lb_N: float = 1.0
    # None: the middle of the bounds (tda.distribute_tensions).
    tau_ref_N: float | None = None
    # Below l / (EA T) for a monotone loop (tda.TdaLengthCorrection): 0.3 of
    # it on ACROBOT's taut cables at 25 Hz.
    k: float = 1.5e-3  # m / (N s)
    # The sensors' accuracy: errors within it are left alone.
    deadband_N: float = 0.24

    def validate(self, where: str = "tda") -> None:
        """Refuses a bad rate, bound or gain, naming the field. The bounds
        against the robot and the gain rule are Scenario's checks."""
        tension_loop_rate(self.rate_hz, f"{where}.rate_hz", "as the TCA")
        non_negative_number(self.tau_lb_N, f"{where}.tau_lb_N")
        if self.tau_ref_N is not None:
            finite_number(self.tau_ref_N, f"{where}.tau_ref_N")
        non_negative_number(self.k, f"{where}.k")
        non_negative_number(self.deadband_N, f"{where}.deadband_N")


# The TCA's range of loop rates (paper Sec. IV-A), which the TDA keeps.
TENSION_LOOP_RATES_HZ = (25.0, 512.0)


def tension_loop_rate(value, field: str, why: str) -> float:
    """A tension loop's rate in Hz: positive, within TENSION_LOOP_RATES_HZ."""
    rate = positive_number(value, field)
    low, high = TENSION_LOOP_RATES_HZ
    if not low <= rate <= high:
        raise ConfigError(
            f"{field}: expected {low:g} to {high:g} Hz ({why}), got {value}"
        )
    return rate


@dataclasses.dataclass
class ModelErrorConfig:
    """How the true robot differs from the controller's nominal model. Each
    field is a distribution sampled once per run from the scenario seed
    (pydrake.common.schema: a number, !Gaussian, !Uniform, ...).

    Defaults are realistic for a hand-measured prototype: millimetres on the
    exit and anchor points, a few millimetres and half a degree on the camera
    mount, ±10 % on the effective cable stiffness. Sensor bias and noise live
    in the robot's tension_sensor block.
    """

    exit_point_error_m: Distribution = dataclasses.field(
        default_factory=lambda: Gaussian(mean=0.0, stddev=0.002)
    )
    anchor_point_error_m: Distribution = dataclasses.field(
        default_factory=lambda: Gaussian(mean=0.0, stddev=0.001)
    )
    camera_mount_translation_error_m: Distribution = dataclasses.field(
        default_factory=lambda: Gaussian(mean=0.0, stddev=0.002)
    )
    camera_mount_rotation_error_deg: Distribution = dataclasses.field(
        default_factory=lambda: Gaussian(mean=0.0, stddev=0.5)
    )
    cable_EA_scale: Distribution = dataclasses.field(
        default_factory=lambda: Uniform(min=0.9, max=1.1)
    )
    # The robot as built, on top of the robot file's values; zero by default
    # (E1–E6 as before). Per cable: the drum's radius error, a fraction
    # (drum_scale × (1 + it)), and its zero offset (length_offset_m + it).
    drum_scale_error: Distribution = 0.0
    length_offset_error_m: Distribution = 0.0
    # The true camera's intrinsics errors (each of fx and fy × (1 + it); cx
    # and cy + it, px) and lens distortion, Brown–Conrady (k1, k2 radial, p1,
    # p2 tangential, on normalised coordinates); the controller keeps the
    # nominal pinhole.
    focal_length_error: Distribution = 0.0
    principal_point_error_px: Distribution = 0.0
    distortion_k1: Distribution = 0.0
    distortion_k2: Distribution = 0.0
    distortion_p1: Distribution = 0.0
    distortion_p2: Distribution = 0.0
    # The image pipeline's latency jitter: each frame is older by a delay
    # drawn uniformly in [0, this] s (a bound, not a distribution).
    image_latency_jitter_s: float = 0.0

    def validate(self, where: str = "model_errors") -> None:
        """Refuses a distribution that cannot be sampled, naming the field."""
        for f in dataclasses.fields(self):
            if f.name == "image_latency_jitter_s":
                non_negative_number(getattr(self, f.name), f"{where}.{f.name}")
                continue
            validate_distribution(getattr(self, f.name), f"{where}.{f.name}")


@dataclasses.dataclass
class ServoConfig:
    """The servo law in the VisualServoLaw's place, and so the features the
    FeatureExtraction adds for it: "2.5d" the paper's eq. 2 (the default),
    "ibvs" image-based on the tag's four corners, "pbvs" position-based on
    the camera's pose in the desired camera frame (systems.control)."""

    law: str = "2.5d"
    # IBVS's L̂: at the goal (the default: from E1's start, L̂ at the current
    # features leads IBVS into a local minimum), the current features, or
    # their mean.
    ibvs_interaction: str = "desired"

    def validate(self, where: str = "servo") -> None:
        """Refuses a law that is not one of SERVO_LAWS, or an IBVS L̂ that is
        not one of IBVS_INTERACTIONS, naming the field."""
        one_of(self.law, SERVO_LAWS, f"{where}.law")
        one_of(self.ibvs_interaction, IBVS_INTERACTIONS, f"{where}.ibvs_interaction")


@dataclasses.dataclass
class EndConfig:
    """When a run ends (besides its duration)."""

    # Converged: ‖e‖ (m and normalised image units mixed, as s is) below this
    # for converged_hold_s; about 4 px on the image point at f = 400 px.
    converged_tolerance: float = 0.01
    converged_hold_s: float = 0.5
    stop_when_converged: bool = False
    # Failed: the target lost for longer than this.
    target_lost_timeout_s: float = 1.0
    # Failed: the platform is unstable, moving faster than this (the servo
    # moves it at a few cm/s; a fall or a whipping cable is much faster).
    max_speed_m_per_s: float = 1.0

    def validate(self, where: str = "end") -> None:
        """Refuses a bad tolerance, time or speed, naming the field."""
        positive_number(self.converged_tolerance, f"{where}.converged_tolerance")
        non_negative_number(self.converged_hold_s, f"{where}.converged_hold_s")
        non_negative_number(
            self.target_lost_timeout_s, f"{where}.target_lost_timeout_s"
        )
        positive_number(self.max_speed_m_per_s, f"{where}.max_speed_m_per_s")


@dataclasses.dataclass
class Scenario:
    """One closed-loop run: robot, camera, controller, TCA, initial state,
    model errors, simulator and logging."""

    experiment: str = "custom"
    description: str = ""
    robot: str = "acrobot"
    duration_s: float = 10.0
    control_rate_hz: float = 25.0
    # Eq. 2: constant gain, or ViSP's adaptive gain when `adaptive` is set.
    lambda_gain: float = 0.6
    # From the camera's exposure to the command (assembly/closed_loop.py, "Timing").
    latency_s: float = 0.002
    adaptive: AdaptiveGain | None = None
    # The servo law: the paper's 2½D (eq. 2), IBVS or PBVS.
    servo: ServoConfig = dataclasses.field(default_factory=ServoConfig)
    # "tca": eq. 11 (off if tca.enabled is false, which is then "none");
    # "tda": the TDA-based length correction of `tda`; "none": VS alone.
    tension_management: str = "tca"
    tca: TcaConfig = dataclasses.field(default_factory=TcaConfig)
    tda: TdaConfig = dataclasses.field(default_factory=TdaConfig)
    # camera.X_CdT is unset: the servo's goal comes from desired_pose.
    camera: CameraConfig = dataclasses.field(
        default_factory=lambda: CameraConfig(X_CdT=None)
    )
    # The paper's initial platform pose (Sec. IV-B), known to the estimator.
    # A scenario file that sets none takes its robot's initial_pose, if the
    # robot file has one (load_with_overrides); ACROBOT's is this one.
    initial_pose: PoseConfig = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[0.202, 0.118, 0.268], rxyz_deg=[-18.0, 10.0, 4.0]
        )
    )
    # The paper's desired platform pose X_WP*: the servo's goal, as the
    # desired tag pose camera.X_CdT = (X_WP* X_PC)⁻¹ X_WT that validate
    # derives from it (unless camera.X_CdT is set, an advanced override).
    desired_pose: PoseConfig = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[-0.11, -0.20, 0.366], rxyz_deg=[13.0, -20.0, 33.0]
        )
    )
    # Slack added at the initial pose: these cables (1-based) are lengthened.
    slack_cables: list[int] = dataclasses.field(default_factory=lambda: [1, 2])
    slack_m: float = 0.0
    # Every cable is first pretensioned (static solution, tensions ≥ this).
    pretension_min_N: float = 1.0
    # How: "maxmin" maximises the smallest tension (kinematics.static_tensions;
    # on a fully-constrained robot that drives a cable to τ_max), "tda" takes
    # the TDA's tensions closest to tda.tau_ref_N (tda.tension_distribution).
    pretension: str = "maxmin"
    # The platform settles on its cables for this long before t = 0.
    settle_s: float = 3.0
    ideal: bool = False
    model_errors: ModelErrorConfig = dataclasses.field(default_factory=ModelErrorConfig)
    seed: int = 0
    log_rate_hz: float | None = None  # None: the controller rate
    end: EndConfig = dataclasses.field(default_factory=EndConfig)
    # Injected faults (cdpr_drake.model.faults): cable breaks, sensor, camera and
    # winch faults, with times.
    faults: list[FaultConfig] = dataclasses.field(default_factory=list)
    # Error-controlled RK3 at 1e-3 with steps up to the 40 ms control period:
    # fewer derivative evaluations than 1e-4 / 10 ms, and E4 stays within
    # 0.02 mm and 0.005° of RK5 at 1e-9 (tests/simulation/test_accuracy.py).
    # Fixed-step RK2/RK3 at 2-6.5 ms cost as much and were off by 1.4-3.2 mm.
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3",
            accuracy=1e-3,
            max_step_size=0.04,
        )
    )
    record: bool = True
    # Changes to the robot file's fields, `field=value` in YAML syntax with
    # dotted keys, applied in order (`--set robot.FIELD=VALUE` appends one):
    # the robot as built of this run, which the plant simulates and the
    # controller's nominal model drops (Robot.nominal).
    robot_overrides: list[str] = dataclasses.field(default_factory=list)

    # --- derived values -----------------------------------------------------

    @property
    def control_period(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def tca_period(self) -> float:
        return 1.0 / self.tca.rate_hz

    @property
    def tda_period(self) -> float:
        return 1.0 / self.tda.rate_hz

    @property
    def tension_period(self) -> float:
        """The tension loop's period: the sensors sample at the rate of the
        tension management in use."""
        return self.tda_period if self.tension_management == "tda" else self.tca_period

    @property
    def tca_active(self) -> bool:
        """TCA acts: tension_management "tca" with tca.enabled."""
        return self.tension_management == "tca" and self.tca.enabled

    @property
    def log_period(self) -> float:
        return 1.0 / (self.log_rate_hz or self.control_rate_hz)

    def validate(self) -> None:
        """Refuses a bad scenario with one line naming the field: each field
        on its own (its `validate`, or a number check), then the checks that
        relate fields to each other and to the robot. A new bound goes in the
        `validate` of the config that holds the field.

        It also derives the servo's goal, in place: camera.X_CdT, when unset
        or derived before (a pose.DerivedPose), becomes the desired tag pose
        of desired_pose, (X_WP* X_PC)⁻¹ X_WT with the nominal mount, so that
        a scenario validated again after desired_pose changed has the new
        goal."""
        self._validate_fields()
        self._derive_goal()
        self._validate_timing()
        self._validate_against_robot()

    def _derive_goal(self) -> None:
        """camera.X_CdT from desired_pose, unless set explicitly."""
        c = self.camera
        if c.X_CdT is None or isinstance(c.X_CdT, DerivedPose):
            X_CdT = desired_tag_pose(
                self.desired_pose.to_rigid_transform("desired_pose"),
                c.X_PC_transform(),
                c.X_WT_transform(),
            )
            c.X_CdT = pose_config(X_CdT, DerivedPose)

    @property
    def goal_is_derived(self) -> bool:
        """True if the servo's goal camera.X_CdT comes from desired_pose
        (validate derives it) rather than being set."""
        X_CdT = self.camera.X_CdT
        return X_CdT is None or isinstance(X_CdT, DerivedPose)

    def _validate_fields(self) -> None:
        """Each field on its own."""
        limits.plain_name(self.experiment, "experiment")
        limits.at_most(
            positive_number(self.duration_s, "duration_s"),
            limits.MAX_DURATION_S,
            "duration_s",
            "s",
            "11 days; tracking's day-long cap is 86400 s",
        )
        limits.rate_at_most(
            self.control_rate_hz,
            limits.MAX_CONTROL_RATE_HZ,
            "control_rate_hz",
            "a Python update a period; visual servoing's cameras reach 1 kHz",
        )
        positive_number(self.lambda_gain, "lambda_gain")
        non_negative_number(self.latency_s, "latency_s")
        if self.adaptive is not None:
            self.adaptive.validate("adaptive")
        self.servo.validate("servo")
        one_of(self.tension_management, TENSION_MANAGEMENT, "tension_management")
        self.tca.validate("tca")
        self.tda.validate("tda")
        self.camera.validate("camera")
        self.initial_pose.validate("initial_pose")
        self.desired_pose.validate("desired_pose")
        non_negative_number(self.slack_m, "slack_m", "a length", "m")
        non_negative_number(self.pretension_min_N, "pretension_min_N")
        one_of(self.pretension, PRETENSION, "pretension")
        limits.at_most(
            non_negative_number(self.settle_s, "settle_s"),
            limits.MAX_SETTLE_S,
            "settle_s",
            "s",
            "the platform settles on its cables in seconds",
        )
        self.model_errors.validate("model_errors")
        random_seed(self.seed, "seed")
        if self.log_rate_hz is not None:
            limits.rate_at_most(
                self.log_rate_hz,
                limits.MAX_LOG_RATE_HZ,
                "log_rate_hz",
                "six samples a period of the fastest cable mode allowed",
            )
        self.end.validate("end")
        validate_simulator(self.simulator, "simulator")

    def _validate_timing(self) -> None:
        """The latency against the loops' periods."""
        # The tension loop updates latency/2 after its sensors (assembly/closed_loop.py,
        # "Timing"), so 512 Hz (1.95 ms) works with the default 2 ms latency.
        if self.latency_s >= self.control_period or (
            self.latency_s / 2 >= self.tension_period
        ):
            raise ConfigError(
                f"latency_s: expected less than the control period and twice the "
                f"tension loop's period, got {self.latency_s}"
            )

    def _validate_tda_against_robot(self, robot: Robot, X_WP0) -> None:
        """The TDA's bounds, its feasibility at the initial pose and the gain
        rule k EA/l T < 1 of tda.TdaLengthCorrection, when they are used."""
        t, tau_max = self.tda, robot.max_tension
        uses_tda = self.tension_management == "tda"
        if uses_tda and t.tau_lb_N >= tau_max:
            raise ConfigError(
                f"tda.tau_lb_N: expected below the cables' maximum tension "
                f"({tau_max:g} N), got {t.tau_lb_N}"
            )
        lower = [t.tau_lb_N] if uses_tda else []
        lower += [self.pretension_min_N] if self.pretension == "tda" else []
        if t.tau_ref_N is not None and lower:
            if not max(lower) <= t.tau_ref_N <= tau_max:
                raise ConfigError(
                    f"tda.tau_ref_N: expected between {max(lower):g} and "
                    f"{tau_max:g} N, got {t.tau_ref_N}"
                )
        if uses_tda:
            if tension_distribution(robot, X_WP0, t.tau_lb_N, tau_max) is None:
                raise ConfigError(
                    f"tda.tau_lb_N: the TDA finds no tensions in [{t.tau_lb_N:g}, "
                    f"{tau_max:g}] N that hold the platform at initial_pose"
                )
            stiffness = float(np.max(robot.EA / cable_lengths(robot, X_WP0)))
            k_max = 1.0 / (stiffness * self.tda_period)
            if t.k >= k_max:
                raise ConfigError(
                    f"tda.k: expected below l / (EA T) = {k_max:.3g} m/(N s) on "
                    f"the stiffest cable at initial_pose (a monotone tension "
                    f"loop, tda.TdaLengthCorrection), got {t.k}"
                )

    def _validate_against_robot(self) -> None:
        """The checks that need the robot: faults, slack cables, τ_t < τ_max,
        an initial pose the cables can hold, a desired tag pose in view."""
        robot = scenario_robot(self).nominal()
        m = robot.num_cables
        if m < SERVOED_DOF:
            raise ConfigError(
                f"robot: visual servoing of the platform's {SERVOED_DOF} degrees "
                f"of freedom needs at least {SERVOED_DOF} cables; {robot.name} has "
                f"{m} (plant-demo simulates it)"
            )
        validate_faults(self.faults, m)
        for c in self.slack_cables:
            if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= m:
                raise ConfigError(
                    f"slack_cables: expected cable numbers 1 to {m}, got {c!r}"
                )
        tau_max = robot.max_tension
        if self.tca.tau_threshold_N >= tau_max:
            raise ConfigError(
                f"tca.tau_threshold_N: expected below the cables' maximum tension "
                f"({tau_max:g} N, robot.max_tension_N), got {self.tca.tau_threshold_N}"
            )
        if self.pretension_min_N >= tau_max:
            raise ConfigError(
                f"pretension_min_N: expected below the cables' maximum tension "
                f"({tau_max:g} N), got {self.pretension_min_N}"
            )
        X_WP0 = self.initial_pose.to_rigid_transform("initial_pose")
        limits.cable_modes_in_reach(
            robot,
            X_WP0.rotation().matrix(),
            X_WP0.translation(),
            "robot",
            "the scenario's initial_pose",
        )
        if static_tensions(robot, X_WP0, tau_min=0.0) is None:
            raise ConfigError(
                f"initial_pose: the cables cannot hold the platform at "
                f"xyz {list(self.initial_pose.xyz)} m, "
                f"rxyz {list(self.initial_pose.rxyz_deg)} deg with tensions "
                f"between 0 and {tau_max:g} N"
            )
        if static_tensions(robot, X_WP0, tau_min=self.pretension_min_N) is None:
            raise ConfigError(
                f"pretension_min_N: the cables cannot hold the platform at "
                f"initial_pose with every tension ≥ {self.pretension_min_N} N"
            )
        self._validate_tda_against_robot(robot, X_WP0)
        c = self.camera
        X_CdT = c.X_CdT_transform()
        k = c.intrinsics
        if not tag_in_view(X_CdT, c.K(), k.width, k.height, c.tag_size_m):
            uv, p_CQ = project_tag_corners(X_CdT, c.K(), c.tag_size_m)
            where = (
                "behind the camera"
                if np.any(p_CQ[:, 2] <= 0)
                else f"corners at {np.round(uv).astype(int).tolist()} px"
            )
            if self.goal_is_derived:
                raise ConfigError(
                    f"desired_pose: the tag is outside the {k.width}×{k.height} "
                    f"px field of view there ({where})"
                )
            raise ConfigError(
                f"camera.X_CdT: the desired tag pose is outside the "
                f"{k.width}×{k.height} px field of view ({where})"
            )

    def to_yaml(self) -> str:
        """The scenario as YAML, without the goal derived from desired_pose
        (loading it back derives it again)."""
        if isinstance(self.camera.X_CdT, DerivedPose):
            camera = dataclasses.replace(self.camera, X_CdT=None)
            return yaml_dump_typed(dataclasses.replace(self, camera=camera))
        return yaml_dump_typed(self)

    def to_dict(self) -> dict:
        """The scenario as run, for meta.json: with the derived goal
        camera.X_CdT (once validated)."""
        return yaml_load(data=yaml_dump_typed(self)) or {}


def validate_distribution(d, field: str) -> None:
    """Refuses a scalar distribution (a number, !Gaussian, !Uniform, ...)
    that cannot be sampled: finite numbers, a non-negative stddev, min ≤ max,
    at least one value."""
    if isinstance(d, Gaussian):
        finite_number(d.mean, f"{field}.mean")
        non_negative_number(d.stddev, f"{field}.stddev")
    elif isinstance(d, Uniform):
        finite_number(d.min, f"{field}.min")
        finite_number(d.max, f"{field}.max")
        if d.min > d.max:
            raise ConfigError(f"{field}.max: expected ≥ min ({d.min}), got {d.max}")
    elif isinstance(d, UniformDiscrete):
        if len(d.values) == 0:
            raise ConfigError(f"{field}.values: expected at least one value")
        for i, v in enumerate(d.values):
            finite_number(v, f"{field}.values[{i}]")
    elif isinstance(d, Deterministic):
        finite_number(d.value, f"{field}.value")
    else:
        finite_number(d, field)


def validate_simulator(config: SimulatorConfig, where: str = "simulator") -> None:
    """Refuses a bad Drake SimulatorConfig (Drake's type, so a function here
    rather than a method), naming the field."""
    one_of(
        config.integration_scheme,
        GetIntegrationSchemes(),
        f"{where}.integration_scheme",
    )
    accuracy = positive_number(config.accuracy, f"{where}.accuracy")
    step = positive_number(config.max_step_size, f"{where}.max_step_size")
    limits.simulator_step(step, accuracy, where)
    non_negative_number(config.target_realtime_rate, f"{where}.target_realtime_rate")


def load_robot_checked(name_or_path: str) -> Robot:
    """load_robot, with an unreadable file (a folder, not UTF-8 text, no
    permission) refused as bad input."""
    try:
        return load_robot(name_or_path)
    except (OSError, UnicodeDecodeError) as e:
        reason = "not UTF-8 text" if isinstance(e, UnicodeDecodeError) else e.strerror
        raise ConfigError(
            f"robot: cannot read file {name_or_path} ({reason})"
        ) from None


def builtin_scenarios() -> list[str]:
    folder = resources.files("cdpr_drake") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def scenario_text(name_or_path: str) -> str:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return read_text(name_or_path, "scenario")
    builtin = resources.files("cdpr_drake") / "scenarios" / f"{name_or_path}.yaml"
    if not builtin.is_file():
        raise ConfigError(
            f"experiment: expected one of {builtin_scenarios()} or a YAML file, "
            f"got {name_or_path!r}"
        )
    return builtin.read_text()


def apply_overrides(schema, config, overrides=(), where: str = "scenario"):
    """`key=value` overrides in YAML syntax with dotted keys, each loaded
    over `config` (a dataclass of type `schema`) so far; returns (the
    result, the dotted keys they set, with their parents). Not validated."""
    keys = set()
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set: expected key=value, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        if not key or any(not k for k in key.split(".")):
            raise ConfigError(f"--set: expected a dotted key, got {key!r}")
        if key.startswith("robot.") and hasattr(config, "robot_overrides"):
            # A field of the robot file: kept for scenario_robot to apply.
            config.robot_overrides = [*config.robot_overrides, f"{key[6:]}={value}"]
            keys |= {"robot_overrides"}
            continue
        # Nest the dotted key as YAML and load it over the config so far.
        text = ""
        for depth, part in enumerate(key.split(".")):
            text += "  " * depth + f"{part}:" + ("\n" if depth < key.count(".") else "")
        config = load_yaml(schema, f"{text} {value}\n", where, defaults=config)
        keys |= dotted_keys(yaml_load(data=f"{text} {value}\n"))
    return config, keys


def dotted_keys(mapping, prefix: str = "") -> set[str]:
    """Every key of a nested mapping as a dotted path, parents included:
    {a: {b: 1}} gives {"a", "a.b"}."""
    keys = set()
    if isinstance(mapping, dict):
        for key, value in mapping.items():
            path = f"{prefix}{key}"
            keys |= {path} | dotted_keys(value, path + ".")
    return keys


def relative_to_file(robot: str, folder: Path) -> str:
    """A robot that names a relative path (a YAML file, or caspr:PATH) taken
    from `folder`, the scenario file's; a built-in name or an absolute path
    as it is."""
    prefix = "caspr:" if robot.startswith("caspr:") else ""
    path = Path(robot[len(prefix) :])
    is_path = prefix or path.suffix in (".yaml", ".yml") or len(path.parts) > 1
    if not is_path or path.is_absolute():
        return robot
    return prefix + str(folder / path)


def _robot_initial_pose(robot: str) -> PoseConfig | None:
    """The robot file's initial_pose, or None (also for a robot that does
    not load: validate says why)."""
    try:
        pose = load_robot_checked(robot).initial_pose
    except ConfigError:
        return None
    return None if pose is None else copy.deepcopy(pose)


def _check_goal_agrees(scenario) -> None:
    """Refuses a scenario that sets both desired_pose and camera.X_CdT more
    than 1 mm or 0.1° apart (skipped where a pose is bad: validate says
    which)."""
    c = scenario.camera
    try:
        X_CdT = c.X_CdT_transform()
        derived = desired_tag_pose(
            scenario.desired_pose.to_rigid_transform("desired_pose"),
            c.X_PC_transform(),
            c.X_WT_transform(),
        )
    except (ConfigError, TypeError, ValueError):
        return
    dX = derived.InvertAndCompose(X_CdT)
    distance = float(np.linalg.norm(dX.translation()))
    angle = float(np.degrees(dX.rotation().ToAngleAxis().angle()))
    if distance > GOAL_AGREEMENT_M or angle > GOAL_AGREEMENT_DEG:
        raise ConfigError(
            f"camera.X_CdT: {1e3 * distance:.1f} mm and {angle:.2f} deg from the "
            f"desired tag pose of desired_pose, (X_WP* X_PC)⁻¹ X_WT; expected "
            f"within {1e3 * GOAL_AGREEMENT_M:g} mm and {GOAL_AGREEMENT_DEG:g} deg, "
            f"or only one of the two (desired_pose drives the servo, "
            f"camera.X_CdT overrides it)"
        )


# How far a scenario's camera.X_CdT and desired_pose may disagree.
GOAL_AGREEMENT_M = 1e-3
GOAL_AGREEMENT_DEG = 0.1


def load_with_overrides(schema, name_or_path: str, overrides=()):
    """A scenario of type `schema` (Scenario or a subclass) from a built-in
    name or a YAML file, then `key=value` overrides in YAML syntax with
    dotted keys, each loaded over the result so far; not validated.

    What the file and the overrides set decides three things. A relative
    robot path in the file is taken from the file's folder. A scenario that
    sets no initial_pose takes its robot's, if the robot file has one. One
    that sets camera.X_CdT and desired_pose must have them agree (within
    GOAL_AGREEMENT_M and _DEG); one that sets camera.X_CdT alone has the
    desired_pose that puts the tag there."""
    text = scenario_text(name_or_path)
    document = load_yaml(schema, text, "scenario", source=name_or_path)
    written = dotted_keys(yaml_load(data=text) if text.strip() else {})
    if "robot" in written and Path(name_or_path).suffix in (".yaml", ".yml"):
        document.robot = relative_to_file(document.robot, Path(name_or_path).parent)
    scenario, overridden = apply_overrides(schema, copy.deepcopy(document), overrides)
    given = written | overridden
    if "initial_pose" not in written:
        pose = _robot_initial_pose(scenario.robot)
        if pose is not None:
            # Overrides of initial_pose's fields go over the robot's.
            document.initial_pose = pose
            scenario, _ = apply_overrides(schema, document, overrides)
    if "camera.X_CdT" in given and scenario.camera.X_CdT is not None:
        if "desired_pose" in given:
            _check_goal_agrees(scenario)
        else:
            _set_desired_pose_from_goal(scenario)
    return scenario


def _set_desired_pose_from_goal(scenario) -> None:
    """desired_pose := X_WT X_CdT⁻¹ X_PC⁻¹, the pose that sees the tag at the
    given camera.X_CdT (left as it is where a pose is bad)."""
    c = scenario.camera
    try:
        X_WPd = c.X_WT_transform() @ c.X_CdT_transform().inverse()
        scenario.desired_pose = pose_config(X_WPd @ c.X_PC_transform().inverse())
    except (ConfigError, TypeError, ValueError):
        return


def load_scenario(name_or_path: str = "E4", overrides=()) -> Scenario:
    """A built-in experiment (E1–E6, ...) or a YAML file, then `key=value`
    overrides in YAML syntax with dotted keys (`tca.k_c=0.02`,
    `model_errors.cable_EA_scale=!Gaussian {mean: 1, stddev: 0.05}`),
    validated."""
    scenario = load_with_overrides(Scenario, name_or_path, overrides)
    scenario.validate()
    return scenario


@dataclasses.dataclass
class Models:
    """What the controller believes (nominal) and what the plant simulates
    (true), sampled from the scenario's model errors and seed."""

    nominal_robot: Robot
    true_robot: Robot
    nominal_X_PC: RigidTransform
    true_X_PC: RigidTransform
    samples: dict
    # The true camera's lens and jitter (None: the nominal pinhole).
    true_camera_lens: CameraLens | None = None

    def to_meta(self) -> dict:
        """The meta.json fields of both models: the robots, and the camera
        mounts as 4×4 matrices (what analysis needs to redo eq. 10 offline)."""
        return dict(
            robot=self.true_robot.to_meta(),
            nominal_robot=self.nominal_robot.to_meta(),
            true_X_PC=self.true_X_PC.GetAsMatrix4().tolist(),
            nominal_X_PC=self.nominal_X_PC.GetAsMatrix4().tolist(),
        )


def scenario_robot(scenario: Scenario) -> Robot:
    """The scenario's robot as built: its robot file (load_robot_checked)
    with robot_overrides applied, validated; bad input names the field as
    robot.FIELD."""
    robot = load_robot_checked(scenario.robot)
    if not scenario.robot_overrides:
        return robot
    config, _ = apply_overrides(
        RobotConfig, copy.deepcopy(robot.config), scenario.robot_overrides, "robot"
    )
    return Robot.from_config(config)


def _pretension_tensions(scenario: Scenario, robot: Robot, X_WP0):
    """The tensions assembly.closed_loop.initial_lengths pretensions the
    robot with (its choice of rule), or None where there are none."""
    if scenario.pretension == "tda":
        return tension_distribution(
            robot, X_WP0, scenario.pretension_min_N, tau_ref=scenario.tda.tau_ref_N
        )
    return static_tensions(robot, X_WP0, tau_min=scenario.pretension_min_N)


def _home(scenario: Scenario, true: Robot, errors) -> Robot:
    """The true robot as built, homed at the initial pose: the winches count
    what the paper's model gives for the pretension there
    (initial_lengths), and the drums' offsets are those that have the
    platform hold those tensions there (cables.homed), plus the
    zero-offset errors."""
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    tau = _pretension_tensions(scenario, true, X_WP0)
    if tau is None:  # initial_lengths refuses it, naming the seed
        return true
    return homed(true, X_WP0, tau, unstretched_lengths(true, X_WP0, tau), errors)


def make_models(scenario: Scenario) -> Models:
    """The nominal robot (the controller's: Robot.nominal of the scenario's
    robot) and the true robot (the robot as built, with the model errors
    drawn from the seed, homed at the initial pose); with `ideal`, the
    nominal robot is the truth as well."""
    built = scenario_robot(scenario)
    nominal = built.nominal()
    X_PC = scenario.camera.X_PC_transform()
    if scenario.ideal:
        return Models(nominal, nominal, X_PC, X_PC, samples={})
    generator = RandomGenerator(scenario.seed)
    e = scenario.model_errors

    def draw(distribution, shape):
        d = ToDistribution(distribution)
        return np.array(
            [d.Sample(generator) for _ in range(int(np.prod(shape)))]
        ).reshape(shape)

    m = nominal.num_cables
    dA = draw(e.exit_point_error_m, (m, 3))
    dB = draw(e.anchor_point_error_m, (m, 3))
    dp = draw(e.camera_mount_translation_error_m, (3,))
    drpy = np.radians(draw(e.camera_mount_rotation_error_deg, (3,)))
    ea_scale = draw(e.cable_EA_scale, (m,))
    # Drawn after the others, so that their samples stay those of before.
    drum = draw(e.drum_scale_error, (m,))
    offset = draw(e.length_offset_error_m, (m,))
    lens = _draw_lens(e, draw)
    changes = dict(
        exit_points_W=(nominal.p_WA + dA).tolist(),
        anchor_points_P=(nominal.p_PB + dB).tolist(),
        cable_EA_N=(nominal.EA * ea_scale).tolist(),
    )
    samples = {
        "exit_point_error_m": dA,
        "anchor_point_error_m": dB,
        "camera_mount_translation_error_m": dp,
        "camera_mount_rotation_error_rad": drpy,
        "cable_EA_scale": ea_scale,
    }
    if built.is_ideal and not (np.any(drum) or np.any(offset)):
        true = nominal.with_changes(**changes)
    else:
        # The pulleys (per cable) move with their exit points' errors.
        changes.update(
            pulleys=[],
            pulley_radius_m=built.pulley_radius.tolist(),
            pulley_axis_W=built.pulley_axis_W.tolist(),
            pulley_fixed_point_W=(built.p_WF + dA).tolist(),
            drum_scale=(built.drum_scale * (1.0 + drum)).tolist(),
        )
        true = _home(scenario, built.with_changes(**changes), offset)
        samples["drum_scale_error"] = drum
        samples["length_offset_error_m"] = offset
    true_X_PC = X_PC.multiply(RigidTransform(RollPitchYaw(drpy), dp))
    if lens is not None:
        samples.update(
            camera_focal_scale=lens.focal_scale,
            camera_principal_point_error_px=lens.principal_point_px,
            camera_distortion=lens.distortion,
        )
    return Models(nominal, true, X_PC, true_X_PC, samples, lens)


def _draw_lens(e: ModelErrorConfig, draw) -> CameraLens | None:
    """The true camera's CameraLens, or None for the nominal pinhole without
    jitter."""
    lens = dict(
        focal_scale=1.0 + draw(e.focal_length_error, (2,)),
        principal_point_px=draw(e.principal_point_error_px, (2,)),
        distortion=np.concatenate(
            [
                draw(e.distortion_k1, (1,)),
                draw(e.distortion_k2, (1,)),
                draw(e.distortion_p1, (1,)),
                draw(e.distortion_p2, (1,)),
            ]
        ),
        latency_jitter_s=float(e.image_latency_jitter_s),
    )
    if (
        np.all(lens["focal_scale"] == 1.0)
        and not np.any(lens["principal_point_px"])
        and not np.any(lens["distortion"])
        and lens["latency_jitter_s"] == 0.0
    ):
        return None
    return CameraLens(**lens)


def tension_management_overrides(mode) -> list[str]:
    """The scenario overrides of --tension-management; asking for "tca" also
    switches tca.enabled on (tca with tca.enabled false is "none")."""
    if mode is None:
        return []
    return [f"tension_management={mode}"] + (
        ["tca.enabled=true"] if mode == "tca" else []
    )
