"""Scenarios: everything a closed-loop run needs, as one YAML-able dataclass
(Drake's hardware_sim pattern). Experiments E1–E6 are data, not code: they
ship as `cdpr_drake/scenarios/*.yaml` and differ only in their fields.
"""

import dataclasses
import math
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
    positive_number,
)
from cdpr_drake.model.camera import (
    CameraConfig,
    PoseConfig,
    project_tag_corners,
    tag_in_view,
)
from cdpr_drake.model.control import AdaptiveGain
from cdpr_drake.model.faults import FaultConfig, validate_faults
from cdpr_drake.model.kinematics import static_tensions
from cdpr_drake.model.robot import Robot, load_robot

# A scalar distribution, as pydrake.common.schema.DistributionVariant in C++.
Distribution = float | Deterministic | Gaussian | Uniform | UniformDiscrete


@dataclasses.dataclass
class TcaConfig:
    """The tension correction algorithm, eq. 11 (paper Sec. III, IV-A)."""

    enabled: bool = True
    rate_hz: float = 25.0
    tau_threshold_N: float = 1.0
    k_c: float = 0.04  # m / (N s)


TENSION_MANAGEMENT = ("tca", "tda", "none")


@dataclasses.dataclass
class TdaConfig:
    """Kraus-style tension management (cdpr_drake.tda), used when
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
    # From the camera's exposure to the command (closed_loop.py, "Timing").
    latency_s: float = 0.002
    adaptive: AdaptiveGain | None = None
    # "tca": eq. 11 (off if tca.enabled is false, which is then "none");
    # "tda": the TDA-based length correction of `tda`; "none": VS alone.
    tension_management: str = "tca"
    tca: TcaConfig = dataclasses.field(default_factory=TcaConfig)
    tda: TdaConfig = dataclasses.field(default_factory=TdaConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    # The paper's initial platform pose (Sec. IV-B), known to the estimator.
    initial_pose: PoseConfig = dataclasses.field(
        default_factory=lambda: PoseConfig(
            xyz=[0.202, 0.118, 0.268], rxyz_deg=[-18.0, 10.0, 4.0]
        )
    )
    # The paper's desired platform pose: ground truth for reports only; the
    # controller's goal is the desired tag pose camera.X_CdT.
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
    # Injected faults (cdpr_drake.faults): cable breaks, sensor, camera and
    # winch faults, with times.
    faults: list[FaultConfig] = dataclasses.field(default_factory=list)
    # Error-controlled RK3 at 1e-3 with steps up to the 40 ms control period:
    # 30 % fewer derivative evaluations than 1e-4 / 10 ms, and E4 stays within
    # 0.02 mm and 0.005° of RK5 at 1e-9 (tests/test_accuracy.py). Fixed-step
    # RK2/RK3 at 2-6.5 ms cost as much and were off by 1.4-3.2 mm.
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3",
            accuracy=1e-3,
            max_step_size=0.04,
        )
    )
    record: bool = True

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
        """Refuses a bad scenario with one line naming the field."""
        positive_number(self.duration_s, "duration_s")
        positive_number(self.control_rate_hz, "control_rate_hz")
        positive_number(self.lambda_gain, "lambda_gain")
        positive_number(self.tca.rate_hz, "tca.rate_hz")
        if not 25.0 <= self.tca.rate_hz <= 512.0:
            raise ConfigError(
                f"tca.rate_hz: expected 25 to 512 Hz (paper Sec. IV-A), got "
                f"{self.tca.rate_hz}"
            )
        if not (isinstance(self.tca.k_c, int | float) and self.tca.k_c >= 0):
            raise ConfigError(f"tca.k_c: expected a number ≥ 0, got {self.tca.k_c}")
        if not math.isfinite(self.tca.tau_threshold_N):
            raise ConfigError("tca.tau_threshold_N: expected a finite number")
        self._validate_tension_management()
        if self.log_rate_hz is not None:
            positive_number(self.log_rate_hz, "log_rate_hz")
        if not (isinstance(self.slack_m, int | float) and self.slack_m >= 0):
            raise ConfigError(f"slack_m: expected a length ≥ 0 m, got {self.slack_m}")
        non_negative_number(self.settle_s, "settle_s")
        non_negative_number(self.latency_s, "latency_s")
        # The tension loop updates latency/2 after its sensors (closed_loop.py,
        # "Timing"), so 512 Hz (1.95 ms) works with the default 2 ms latency.
        if self.latency_s >= self.control_period or (
            self.latency_s / 2 >= self.tension_period
        ):
            raise ConfigError(
                f"latency_s: expected less than the control period and twice the "
                f"tension loop's period, got {self.latency_s}"
            )
        non_negative_number(self.pretension_min_N, "pretension_min_N")
        self.camera.validate()
        if self.adaptive is not None:
            self.adaptive.validate("adaptive")
        for name in ("initial_pose", "desired_pose"):
            pose = getattr(self, name)
            if len(pose.xyz) != 3 or len(pose.rxyz_deg) != 3:
                raise ConfigError(f"{name}: expected xyz and rxyz_deg of 3 numbers")
            if not np.all(np.isfinite(pose.xyz + pose.rxyz_deg)):
                raise ConfigError(f"{name}: expected finite numbers")
        positive_number(self.end.converged_tolerance, "end.converged_tolerance")
        non_negative_number(self.end.converged_hold_s, "end.converged_hold_s")
        non_negative_number(self.end.target_lost_timeout_s, "end.target_lost_timeout_s")
        positive_number(self.end.max_speed_m_per_s, "end.max_speed_m_per_s")
        for name, seed in (("seed", self.seed), ("camera.seed", self.camera.seed)):
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ConfigError(f"{name}: expected a whole number, got {seed!r}")
            if not 0 <= seed < 2**32:
                raise ConfigError(f"{name}: expected 0 to 2**32 - 1, got {seed}")
        for f in dataclasses.fields(self.model_errors):
            _distribution(getattr(self.model_errors, f.name), f"model_errors.{f.name}")
        scheme = self.simulator.integration_scheme
        if scheme not in GetIntegrationSchemes():
            raise ConfigError(
                f"simulator.integration_scheme: expected one of "
                f"{GetIntegrationSchemes()}, got {scheme!r}"
            )
        positive_number(self.simulator.accuracy, "simulator.accuracy")
        positive_number(self.simulator.max_step_size, "simulator.max_step_size")
        non_negative_number(
            self.simulator.target_realtime_rate, "simulator.target_realtime_rate"
        )
        self._validate_against_robot()

    def _validate_tension_management(self) -> None:
        if self.tension_management not in TENSION_MANAGEMENT:
            raise ConfigError(
                f"tension_management: expected one of {list(TENSION_MANAGEMENT)}, "
                f"got {self.tension_management!r}"
            )
        if self.pretension not in ("maxmin", "tda"):
            raise ConfigError(
                f"pretension: expected 'maxmin' or 'tda', got {self.pretension!r}"
            )
        t = self.tda
        positive_number(t.rate_hz, "tda.rate_hz")
        if not 25.0 <= t.rate_hz <= 512.0:
            raise ConfigError(
                f"tda.rate_hz: expected 25 to 512 Hz (as the TCA), got {t.rate_hz}"
            )
        non_negative_number(t.tau_lb_N, "tda.tau_lb_N")
        if t.tau_ref_N is not None:
            finite_number(t.tau_ref_N, "tda.tau_ref_N")
        non_negative_number(t.k, "tda.k")
        non_negative_number(t.deadband_N, "tda.deadband_N")

    def _validate_tda_against_robot(self, robot: Robot, X_WP0) -> None:
        """The TDA's bounds, its feasibility at the initial pose and the gain
        rule k EA/l T < 1 of tda.TdaLengthCorrection, when they are used."""
        from cdpr_drake.model.kinematics import cable_lengths
        from cdpr_drake.model.tda import tension_distribution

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
        robot = load_robot_checked(self.robot)
        m = robot.num_cables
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
            raise ConfigError(
                f"camera.X_CdT: the desired tag pose is outside the "
                f"{k.width}×{k.height} px field of view ({where})"
            )

    def to_yaml(self) -> str:
        return yaml_dump_typed(self)

    def to_dict(self) -> dict:
        return yaml_load(data=self.to_yaml()) or {}


def _distribution(d, field: str) -> None:
    """A model-error distribution that can be sampled: finite numbers, a
    non-negative stddev, min ≤ max, at least one value."""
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
        try:
            return path.read_text()
        except (OSError, UnicodeDecodeError) as e:
            reason = (
                "not UTF-8 text" if isinstance(e, UnicodeDecodeError) else e.strerror
            )
            raise ConfigError(
                f"scenario: cannot read file {name_or_path} ({reason})"
            ) from None
    builtin = resources.files("cdpr_drake") / "scenarios" / f"{name_or_path}.yaml"
    if not builtin.is_file():
        raise ConfigError(
            f"experiment: expected one of {builtin_scenarios()} or a YAML file, "
            f"got {name_or_path!r}"
        )
    return builtin.read_text()


def load_scenario(name_or_path: str = "E4", overrides=()) -> Scenario:
    """A built-in experiment (E1–E6, ...) or a YAML file, then `key=value`
    overrides in YAML syntax with dotted keys (`tca.k_c=0.02`,
    `model_errors.cable_EA_scale=!Gaussian {mean: 1, stddev: 0.05}`)."""
    scenario = load_yaml(Scenario, scenario_text(name_or_path), "scenario")
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set: expected key=value, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        if not key or any(not k for k in key.split(".")):
            raise ConfigError(f"--set: expected a dotted key, got {key!r}")
        # Nest the dotted key as YAML and load it over the scenario so far.
        text = ""
        for depth, part in enumerate(key.split(".")):
            text += "  " * depth + f"{part}:" + ("\n" if depth < key.count(".") else "")
        scenario = load_yaml(
            Scenario, f"{text} {value}\n", "scenario", defaults=scenario
        )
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

    def to_meta(self) -> dict:
        """The meta.json fields of both models: the robots, and the camera
        mounts as 4×4 matrices (what analysis needs to redo eq. 10 offline)."""
        return dict(
            robot=self.true_robot.to_meta(),
            nominal_robot=self.nominal_robot.to_meta(),
            true_X_PC=self.true_X_PC.GetAsMatrix4().tolist(),
            nominal_X_PC=self.nominal_X_PC.GetAsMatrix4().tolist(),
        )


def make_models(scenario: Scenario) -> Models:
    nominal = load_robot(scenario.robot)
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
    true = nominal.with_changes(
        exit_points_W=(nominal.p_WA + dA).tolist(),
        anchor_points_P=(nominal.p_PB + dB).tolist(),
        cable_EA_N=(nominal.EA * ea_scale).tolist(),
    )
    true_X_PC = X_PC.multiply(RigidTransform(RollPitchYaw(drpy), dp))
    samples = {
        "exit_point_error_m": dA,
        "anchor_point_error_m": dB,
        "camera_mount_translation_error_m": dp,
        "camera_mount_rotation_error_rad": drpy,
        "cable_EA_scale": ea_scale,
    }
    return Models(nominal, true, X_PC, true_X_PC, samples)


def tension_management_overrides(mode) -> list[str]:
    """The scenario overrides of --tension-management; asking for "tca" also
    switches tca.enabled on (tca with tca.enabled false is "none")."""
    if mode is None:
        return []
    return [f"tension_management={mode}"] + (
        ["tca.enabled=true"] if mode == "tca" else []
    )
