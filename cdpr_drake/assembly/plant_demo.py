"""The plant demo: a robot driven by a scripted winch profile that makes
cables slack and taut again, with no controller in the loop.

Start. The requested pose is the demo's initial_pose (`--set
initial_pose.xyz=[...]`), else the robot file's initial_pose, else
`default_initial_pose` (the middle of the frame, level). The platform is
held there by the max-min statics of every closed-loop run, or, where the
cables cannot hold it there (generically with fewer than 6 cables), at the
nearest pose where they can (geometrico-static; model/statics.py), and
starts at rest. A start the cables cannot give is refused in one line.

Profile (8 s), from that start (robot file's `plant_demo` block, or
generated from the robot; robot.DemoProfileConfig):

    0.5–1.0 s  first_cables paid out by first_m; held until 2.0 s
    2.0–3.0 s  paid back in (taut again)
    3.0–5.0 s  the lengths follow a move of the platform by move_m
    5.0–5.5 s  second_cables paid out by second_m; held until 6.0 s
    6.0–7.0 s  paid back in

ACROBOT's file gives the profile of the paper's robot: C1, C2 by 4 cm (they
go slack), a 3 cm move in x, −y, z, C5, C6 by 3 cm (the platform swings
towards them and C1, C2 go slack instead, a slack transfer).

The platform moves through the lengths it is given, not a controller's, so
this is a test bed for the cable law and the log format.
"""

import copy
import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.assembly.parts import add_cable_robot, add_loggers, export_outputs
from cdpr_drake.common.errors import ConfigError, positive_number, random_seed
from cdpr_drake.model import limits
from cdpr_drake.model.camera import PoseConfig
from cdpr_drake.model.kinematics import pose_from_xyz_rxyz_deg, pretensioned_lengths
from cdpr_drake.model.robot import DemoProfileConfig, Robot
from cdpr_drake.model.scenario import apply_overrides
from cdpr_drake.model.statics import MAXMIN, Statics, hold_platform
from cdpr_drake.systems.plant import CablePlant
from cdpr_drake.systems.visualizer import add_visualizer

# The paper's initial pose (Sec. IV-B), ViSP Rxyz Euler angles: ACROBOT's
# initial_pose, and the demo's start when no robot is given.
X_WP0_XYZ = [0.202, 0.118, 0.268]
X_WP0_RXYZ_DEG = [-18.0, 10.0, 4.0]

DURATION_S = 8.0

# Every cable is pretensioned to at least this at the start (N).
PRETENSION_MIN_N = 1.0

# The generated profile: each cable of a pair is paid out by this fraction
# of its length at the start.
FIRST_FRACTION = 0.04
SECOND_FRACTION = 0.03


@dataclasses.dataclass
class LengthProfile:
    """Piecewise-linear unstretched lengths: knots `t` (N) and `l` (N × m)."""

    t: np.ndarray
    l: np.ndarray

    def trajectory(self) -> PiecewisePolynomial:
        """The lengths as a first-order hold (its derivative: the command)."""
        return PiecewisePolynomial.FirstOrderHold(self.t, self.l.T)

    def __call__(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.t, col) for col in self.l.T])


def _ramp(t, t0, t1, t2, t3, amount):
    """0 before t0, rising to `amount` at t1, held to t2, back to 0 at t3."""
    return np.interp(t, [t0, t1, t2, t3], [0.0, amount, amount, 0.0])


def default_initial_pose(robot: Robot) -> PoseConfig:
    """The start of a robot whose file gives no initial_pose: level, under
    the middle of the exit points, halfway between the floor (z = 0, or the
    lowest exit point if lower) and the highest exit point."""
    lo, hi = robot.p_WA.min(axis=0), robot.p_WA.max(axis=0)
    z = (min(lo[2], 0.0) + hi[2]) / 2
    xy = (lo[:2] + hi[:2]) / 2
    return PoseConfig(xyz=[float(xy[0]), float(xy[1]), float(z)])


def initial_pose(robot: Robot | None = None) -> RigidTransform:
    """The demo's requested start on `robot`: its initial_pose, else
    default_initial_pose; with no robot, the paper's initial pose (which is
    ACROBOT's)."""
    if robot is None:
        return pose_from_xyz_rxyz_deg(X_WP0_XYZ, X_WP0_RXYZ_DEG)
    pose = robot.initial_pose or default_initial_pose(robot)
    return pose.to_rigid_transform("robot.initial_pose")


@dataclasses.dataclass
class ResolvedProfile:
    """A DemoProfileConfig with every field a number: the cables (0-based)
    and what each is paid out by (m), and the move (m, in W)."""

    first_cables: list[int]
    first_m: np.ndarray
    move_m: np.ndarray
    second_cables: list[int]
    second_m: np.ndarray


def resolve_profile(
    robot: Robot, start: Statics, config: DemoProfileConfig | None
) -> ResolvedProfile:
    """config's fields, the unset ones generated from the robot (see
    robot.DemoProfileConfig) at the start's lengths."""
    config = config or DemoProfileConfig()
    m = robot.num_cables
    middle = m // 2
    first = config.first_cables or [1, 2][:m]
    second = config.second_cables or sorted({middle % m + 1, (middle + 1) % m + 1})
    first = [c - 1 for c in first]
    second = [c - 1 for c in second]

    def amounts(cables, value, fraction):
        if value is not None:
            return np.full(len(cables), float(value))
        return fraction * start.lengths[cables]

    return ResolvedProfile(
        first_cables=first,
        first_m=amounts(first, config.first_m, FIRST_FRACTION),
        move_m=np.asarray(config.move_m or [0.0, 0.0, 0.0], dtype=float),
        second_cables=second,
        second_m=amounts(second, config.second_m, SECOND_FRACTION),
    )


def length_profile(
    robot: Robot, start: Statics, config: DemoProfileConfig | None, dt: float = 0.25
) -> LengthProfile:
    """The demo's lengths at knots every `dt` seconds (see the module doc),
    from the start's pose and lengths. Along a move the lengths are the
    max-min statics' at each knot's pose (refused where they cannot hold
    the platform, or where the start is not the max-min one)."""
    profile = resolve_profile(robot, start, config)
    moves = bool(np.any(profile.move_m != 0.0))
    if moves and start.method != MAXMIN:
        raise ConfigError(
            "profile.move_m: expected no move (profile.move_m=[0, 0, 0]) where "
            "the cables cannot hold the platform at the requested pose: it "
            "starts at the nearest pose they hold, which its lengths decide"
        )
    X_WP0 = start.X_WP
    t = np.arange(0.0, DURATION_S + 1e-9, dt)
    rows = []
    for ti in t:
        if moves:
            s = np.clip((ti - 3.0) / 2.0, 0.0, 1.0)
            p = X_WP0.translation() + s * profile.move_m
            try:
                l, _ = pretensioned_lengths(
                    robot, RigidTransform(X_WP0.rotation(), p), PRETENSION_MIN_N
                )
            except ValueError:
                raise ConfigError(
                    f"profile.move_m: the cables cannot hold the platform along "
                    f"the move, at xyz {np.round(p, 4).tolist()} m"
                ) from None
        else:
            l = start.lengths
        offset = np.zeros(robot.num_cables)
        for c, amount in zip(profile.first_cables, profile.first_m, strict=True):
            offset[c] += _ramp(ti, 0.5, 1.0, 2.0, 3.0, amount)
        for c, amount in zip(profile.second_cables, profile.second_m, strict=True):
            offset[c] += _ramp(ti, 5.0, 5.5, 6.0, 7.0, amount)
        rows.append(l + offset)
    return LengthProfile(t=t, l=np.array(rows))


def scripted_length_profile(robot: Robot, dt: float = 0.25) -> LengthProfile:
    """The demo's lengths on `robot` from its own start (initial_pose(robot),
    held as the module doc says) and its file's profile."""
    start = hold_platform(robot, initial_pose(robot), PRETENSION_MIN_N)
    return length_profile(robot, start, robot.config.plant_demo, dt)


def make_plant_only_diagram(robot: Robot, profile: LengthProfile):
    """Lengths from the profile, fed straight into the plant (no winches)."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("CablePlant", CablePlant(robot))
    lengths = builder.AddNamedSystem(
        "LengthProfile", TrajectorySource(profile.trajectory())
    )
    builder.Connect(lengths.get_output_port(), plant.cable_length_input)
    diagram = builder.Build()
    return diagram, plant


def default_simulator_config() -> SimulatorConfig:
    """The demo's integrator: error-controlled RK3."""
    # RK3 with error control: 8 s of the demo in ~3.4k derivative evaluations,
    # and within 1 µm of an RK5 run at 1e-10 (benchmark and test_plant).
    return SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-4, max_step_size=0.01
    )


@dataclasses.dataclass
class PlantDemoConfig:
    """The plant demo's settings (a YAML-able dataclass; `--set KEY=VALUE`
    loads over it, as `run` over a scenario)."""

    robot: str = "acrobot"
    duration_s: float = DURATION_S
    log_rate_hz: float = 100.0
    sensor_rate_hz: float = 25.0
    seed: int = 0
    ideal_sensors: bool = False
    # Write DIR/recording.html, a Meshcat replay of the run.
    record: bool = True
    # The requested start (None: the robot's, initial_pose(robot)).
    initial_pose: PoseConfig | None = None
    # The winch profile (None: the robot file's plant_demo block, or one
    # generated from the robot; robot.DemoProfileConfig).
    profile: DemoProfileConfig | None = None

    def validate(self, robot: Robot) -> None:
        """Refuses a bad duration, rate, seed, pose or profile for `robot`
        with one line naming the field."""
        positive_number(self.duration_s, "duration_s")
        positive_number(self.log_rate_hz, "log_rate_hz")
        positive_number(self.sensor_rate_hz, "sensor_rate_hz")
        # The same bounds as a scenario's, for the same reasons (model.limits).
        limits.at_most(
            self.duration_s, limits.MAX_DURATION_S, "duration_s", "s", "a day-long cap"
        )
        limits.rate_at_most(
            self.log_rate_hz, limits.MAX_LOG_RATE_HZ, "log_rate_hz", "the logs' bound"
        )
        limits.rate_at_most(
            self.sensor_rate_hz,
            limits.MAX_CONTROL_RATE_HZ,
            "sensor_rate_hz",
            "one Python update a period",
        )
        random_seed(self.seed, "seed")
        if self.initial_pose is not None:
            self.initial_pose.validate("initial_pose")
        if self.profile is not None:
            self.profile.validate("profile", robot.num_cables)

    def requested_pose(self, robot: Robot) -> RigidTransform:
        """The start asked for: initial_pose if set, else the robot's."""
        if self.initial_pose is None:
            return initial_pose(robot)
        return self.initial_pose.to_rigid_transform("initial_pose")

    def profile_config(self, robot: Robot) -> DemoProfileConfig | None:
        """profile if set, else the robot file's plant_demo block."""
        return self.profile if self.profile is not None else robot.config.plant_demo


def load_plant_demo_config(
    config: PlantDemoConfig, robot: Robot, overrides=()
) -> PlantDemoConfig:
    """`config` for `robot` (the robot config.robot names) with its unset
    start and profile filled from the robot (so that `initial_pose.xyz=...`
    keeps the robot's orientation), then `key=value` overrides in YAML
    syntax with dotted keys (scenario.apply_overrides); validated."""
    config = copy.deepcopy(config)
    if config.initial_pose is None:
        config.initial_pose = copy.deepcopy(
            robot.initial_pose or default_initial_pose(robot)
        )
    if config.profile is None:
        config.profile = copy.deepcopy(robot.config.plant_demo or DemoProfileConfig())
    config, _ = apply_overrides(PlantDemoConfig, config, overrides, "plant-demo")
    config.validate(robot)
    return config


def plant_demo_start(robot: Robot, config: PlantDemoConfig) -> Statics:
    """Where the demo starts and the lengths that hold it there (the module
    doc's Start); bad input is refused in one line (ConfigError)."""
    return hold_platform(robot, config.requested_pose(robot), PRETENSION_MIN_N)


def make_plant_demo_diagram(
    robot: Robot,
    config: PlantDemoConfig,
    meshcat=None,
    start: Statics | None = None,
    profile: LengthProfile | None = None,
):
    """LengthProfile' (velocity commands) → Winches → CablePlant →
    TensionSensors (the cable robot part of Fig. 4, add_cable_robot), with
    loggers, and a CdprVisualizer on the true pose and tensions if a Meshcat
    is given. The profile (None: config's, length_profile) starts at
    `start` (None: plant_demo_start). Returns (diagram, handles): a dict of
    the plant, winches, sensors, loggers and ports (the logged signals by
    name, also exported from the diagram)."""
    start = start or plant_demo_start(robot, config)
    profile = profile or length_profile(robot, start, config.profile_config(robot))
    builder = DiagramBuilder()
    cdpr = add_cable_robot(
        builder,
        robot,
        profile.l[0],
        sensor_period=1.0 / config.sensor_rate_hz,
        seed=config.seed,
        ideal=config.ideal_sensors,
    )
    command = builder.AddNamedSystem(
        "WinchCommand", TrajectorySource(profile.trajectory().derivative())
    )
    builder.Connect(command.get_output_port(), cdpr.cable_velocity_command_input)
    ports = {
        "cable_length": cdpr.winches.cable_length_output,
        "cable_velocity": cdpr.winches.cable_velocity_output,
        "tension_true": cdpr.plant.tension_output,
        "tension_measured": cdpr.tension_measured_output,
        "state": cdpr.plant.state_output,
    }
    loggers = add_loggers(builder, ports, 1.0 / config.log_rate_hz)
    if meshcat is not None:
        add_visualizer(
            builder, meshcat, robot, cdpr.plant.X_WP_output, cdpr.plant.tension_output
        )
    export_outputs(builder, ports)
    diagram = builder.Build()
    diagram.set_name("plant_demo")
    return diagram, dict(
        plant=cdpr.plant,
        winches=cdpr.winches,
        sensors=cdpr.sensors,
        loggers=loggers,
        ports=ports,
    )
