"""The robot model: geometry, inertia, cables, winches and tension sensors.

A robot is data. `RobotConfig` is its schema, loaded from YAML with Drake's
`yaml_load_typed`; `Robot` is the validated, array-valued form that the
kinematics and the systems use. The default robot `acrobot` ships as
`cdpr_drake/robots/acrobot.yaml`.

Frames: W is the world (origin at the centre of the frame's floor, +z up),
P is the platform, whose origin is the pose X_WP. Exit points A_i are fixed in
W (`p_WA`), anchor points B_i are fixed in P (`p_PB`).

Any number of cables m ≥ 1. Several cables may share an exit point (NIST's
RoboCrane: two cables a point) or an anchor point (a cable cam: every cable
to one point). The one geometry refused is a cable whose two ends coincide
at the robot's initial_pose (a cable of zero length pulls in no direction);
it can only be checked there, since B_i moves with the platform. Whether
the cables can hold the platform, and whether a controller can servo its
six degrees of freedom (at least six cables), is for the statics and the
scenario to say.

The robot as built. Per cable, a robot file may give what the paper's model
leaves out (absent or zero where unused, as on ACROBOT's file): a swivel
pulley (`pulley_radius_m`, `pulley_axis_W`, the unit vector along its swivel
axis the way the cable travels as it enters, and `pulley_fixed_point_W`,
where it enters, by default the exit point: CASPR's pulley_radius,
cable_entry_vector and fixed_location; model/pulleys.py), the cable's mass
per length (`cable_mass_per_length_kg_per_m`: a heavy cable sags, the
elastic catenary of model/catenary.py) and the winch's calibration
(`drum_scale` and `length_offset_m`: the unstretched length the drum has
paid out is drum_scale · l + length_offset_m for the length l it counts).
The plant simulates them (systems/plant.py); the controller's nominal model
is `Robot.nominal()`, the same robot without them, as the paper's controller
had it: a point pulley at pulley_fixed_point_W, massless straight cables,
drum_scale 1 and offset 0.
"""

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump

from cdpr_drake.common.config import load_yaml, load_yaml_file
from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    non_negative_number,
    one_of,
    positive_number,
    whole_number,
)
from cdpr_drake.model import limits
from cdpr_drake.model.caspr import is_caspr_spec, load_caspr_fields
from cdpr_drake.model.pose import PoseConfig, has_length, pose_from_xyz_rxyz_deg


@dataclasses.dataclass
class WinchConfig:
    """Winch limits and its velocity loop.

    time_constant_s is the first-order lag of the winch velocity loop; 0 makes
    the winch an ideal integrator of the (clipped) command.
    """

    max_velocity_m_per_s: float = 0.5
    max_acceleration_m_per_s2: float = 5.0
    time_constant_s: float = 0.1

    def validate(self, where: str = "winch") -> None:
        """Refuses bad limits with one line naming the field."""
        positive_number(self.max_velocity_m_per_s, f"{where}.max_velocity_m_per_s")
        positive_number(
            self.max_acceleration_m_per_s2, f"{where}.max_acceleration_m_per_s2"
        )
        T = non_negative_number(self.time_constant_s, f"{where}.time_constant_s")
        limits.winch_time_constant(T, f"{where}.time_constant_s")


# Where a robot's tension sensors measure: near the platform's anchor points
# B_i (the paper's robot), or at the winch (the far end of a heavy cable).
SENSOR_LOCATIONS = ("anchor", "winch")


@dataclasses.dataclass
class TensionSensorConfig:
    """Tension sensors: range, accuracy (bias std) and repeatability (noise
    std), all in N, and where they measure (SENSOR_LOCATIONS): "anchor",
    near B_i, or "winch". The two differ only on a heavy cable, by the
    weight of the cable between them."""

    min_N: float = -25.0
    max_N: float = 75.0
    accuracy_N: float = 0.24
    repeatability_N: float = 0.01
    location: str = "anchor"

    def validate(self, where: str = "tension_sensor") -> None:
        """Refuses a bad range, noise or location with one line naming the
        field."""
        one_of(self.location, SENSOR_LOCATIONS, f"{where}.location")
        finite_number(self.min_N, f"{where}.min_N")
        finite_number(self.max_N, f"{where}.max_N")
        if self.min_N >= self.max_N:
            raise ConfigError(f"{where}.max_N: expected more than min_N ({self.min_N})")
        non_negative_number(self.accuracy_N, f"{where}.accuracy_N")
        non_negative_number(self.repeatability_N, f"{where}.repeatability_N")


@dataclasses.dataclass
class PulleyConfig:
    """A swivel pulley at cable `cable`'s exit (numbered from 1), in CASPR's
    form (base_rotating_pulley): the cable enters it at fixed_location_W
    along cable_entry_vector_W and wraps a pulley of radius_m. Another way
    to write the per-cable fields pulley_fixed_point_W, pulley_axis_W and
    pulley_radius_m of RobotConfig, which a robot gives instead of these
    (not both)."""

    cable: int = 1
    fixed_location_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )
    radius_m: float = 0.0
    cable_entry_vector_W: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 1.0]
    )

    def validate(self, where: str = "pulley", num_cables: int | None = None) -> None:
        """Refuses a bad pulley with one line naming the field (its cable
        against the robot's number of cables, if given)."""
        whole_number(self.cable, f"{where}.cable", minimum=1)
        if num_cables is not None and self.cable > num_cables:
            raise ConfigError(
                f"{where}.cable: expected 1 to {num_cables}, got {self.cable}"
            )
        _array(self.fixed_location_W, (3,), f"{where}.fixed_location_W")
        non_negative_number(self.radius_m, f"{where}.radius_m")
        v = _array(self.cable_entry_vector_W, (3,), f"{where}.cable_entry_vector_W")
        if not np.any(v):
            raise ConfigError(
                f"{where}.cable_entry_vector_W: expected a non-zero vector"
            )


@dataclasses.dataclass
class DemoProfileConfig:
    """The plant demo's winch profile on this robot (assembly/plant_demo.py):
    first_cables paid out by first_m and back in (0.5-3 s), the lengths
    following a move of the platform by move_m in W (3-5 s), then
    second_cables paid out by second_m and back in (5-7 s). Cables are
    numbered from 1. A field left unset is generated from the robot:
    first_cables C1 and C2, second_cables the two after the middle
    (C(m/2 + 1) and C(m/2 + 2)), first_m and second_m a fraction 0.04 and
    0.03 of each cable's length at the start, no move."""

    first_cables: list[int] | None = None
    first_m: float | None = None
    move_m: list[float] | None = None
    second_cables: list[int] | None = None
    second_m: float | None = None

    def validate(self, where: str = "plant_demo", num_cables: int | None = None):
        """Refuses a cable number outside 1..num_cables (1 and up if None),
        a negative amount or a move that is not 3 finite numbers, naming the
        field."""
        for name in ("first_cables", "second_cables"):
            cables = getattr(self, name)
            for c in cables or []:
                if isinstance(c, bool) or not isinstance(c, int):
                    raise ConfigError(f"{where}.{name}: expected cable numbers")
                if c < 1 or (num_cables is not None and c > num_cables):
                    upto = "" if num_cables is None else f" to {num_cables}"
                    raise ConfigError(
                        f"{where}.{name}: expected cable numbers 1{upto}, got {c}"
                    )
        for name in ("first_m", "second_m"):
            if getattr(self, name) is not None:
                non_negative_number(getattr(self, name), f"{where}.{name}")
        if self.move_m is not None:
            _array(self.move_m, (3,), f"{where}.move_m")


@dataclasses.dataclass
class RobotConfig:
    """The YAML schema of a robot. Lists of points are m × 3, in metres."""

    name: str = "robot"
    exit_points_W: list[list[float]] = dataclasses.field(default_factory=list)
    anchor_points_P: list[list[float]] = dataclasses.field(default_factory=list)
    mass_kg: float = 1.0
    com_P: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    inertia_P_about_com: list[list[float]] = dataclasses.field(
        default_factory=lambda: np.eye(3).tolist()
    )
    # One number for every cable, or one per cable.
    cable_EA_N: list[float] = dataclasses.field(default_factory=lambda: [5e3])
    cable_damping_Ns_per_m: list[float] = dataclasses.field(
        default_factory=lambda: [20.0]
    )
    max_tension_N: float = 75.0
    platform_size_m: list[float] = dataclasses.field(
        default_factory=lambda: [0.18, 0.17, 0.07]
    )
    winch: WinchConfig = dataclasses.field(default_factory=WinchConfig)
    tension_sensor: TensionSensorConfig = dataclasses.field(
        default_factory=TensionSensorConfig
    )
    # Swivel pulleys at some exits in CASPR's form (none: the fields below).
    pulleys: list[PulleyConfig] = dataclasses.field(default_factory=list)
    # The robot as built (the module's docstring): one number (or one
    # 3-vector) for every cable, or one per cable; empty: none of it.
    pulley_radius_m: list[float] = dataclasses.field(default_factory=list)
    pulley_axis_W: list[list[float]] = dataclasses.field(default_factory=list)
    pulley_fixed_point_W: list[list[float]] = dataclasses.field(default_factory=list)
    cable_mass_per_length_kg_per_m: list[float] = dataclasses.field(
        default_factory=list
    )
    drum_scale: list[float] = dataclasses.field(default_factory=list)
    length_offset_m: list[float] = dataclasses.field(default_factory=list)
    # Where the platform starts by default (plant-demo, and a scenario that
    # sets no initial_pose of its own); xyz in m, ViSP Rxyz in degrees.
    initial_pose: PoseConfig | None = None
    # The plant demo's winch profile (None: generated from the robot).
    plant_demo: DemoProfileConfig | None = None

    def validate(self, where: str = "robot") -> None:
        """Refuses a bad robot with one line naming the field (the checks of
        Robot.from_config, which also makes the arrays)."""
        _plausible(_validate(self, where), where)


@dataclasses.dataclass(frozen=True)
class Robot:
    """A validated robot, with numpy arrays. Build it with `Robot.from_config`."""

    name: str
    p_WA: np.ndarray  # (m, 3) exit points in W
    p_PB: np.ndarray  # (m, 3) anchor points in P
    mass: float
    p_PScm: np.ndarray  # (3,) centre of mass in P
    I_Scm_P: np.ndarray  # (3, 3) inertia about the CoM, axes of P
    EA: np.ndarray  # (m,) effective axial stiffness, N
    damping: np.ndarray  # (m,) N s / m, acts only while taut
    max_tension: float
    platform_size: np.ndarray
    winch: WinchConfig
    tension_sensor: TensionSensorConfig
    config: RobotConfig
    # The robot as built (None: none of it, as the paper's model).
    pulley_radius: np.ndarray | None = None  # (m,) m
    pulley_axis_W: np.ndarray | None = None  # (m, 3) unit swivel axes
    p_WF: np.ndarray | None = None  # (m, 3) the pulleys' entry points
    cable_mass_per_length: np.ndarray | None = None  # (m,) kg/m
    drum_scale: np.ndarray | None = None  # (m,)
    length_offset: np.ndarray | None = None  # (m,) m

    def __post_init__(self):
        m = self.p_WA.shape[0]
        defaults = dict(
            pulley_radius=np.zeros(m),
            pulley_axis_W=np.tile([0.0, 0.0, 1.0], (m, 1)),
            p_WF=self.p_WA,
            cable_mass_per_length=np.zeros(m),
            drum_scale=np.ones(m),
            length_offset=np.zeros(m),
        )
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)

    @property
    def num_cables(self) -> int:
        return self.p_WA.shape[0]

    @property
    def has_pulleys(self) -> bool:
        """Some cable leaves over a pulley of non-zero radius."""
        return bool(np.any(self.pulley_radius > 0))

    @property
    def has_sag(self) -> bool:
        """Some cable has mass (it sags)."""
        return bool(np.any(self.cable_mass_per_length > 0))

    @property
    def is_ideal(self) -> bool:
        """The paper's model: point pulleys at the exit points, massless
        straight cables, drum_scale 1 and offset 0 on every cable."""
        return not (
            self.has_pulleys
            or self.has_sag
            or np.any(self.drum_scale != 1.0)
            or np.any(self.length_offset != 0.0)
            or np.any(self.p_WF != self.p_WA)
        )

    def nominal(self) -> "Robot":
        """The controller's model of this robot: the same robot with point
        pulleys at pulley_fixed_point_W (the exit points, unless the file
        put the pulleys elsewhere), massless straight cables, drum_scale 1
        and length_offset 0."""
        if self.is_ideal:
            return self
        return self.with_changes(
            exit_points_W=self.p_WF.tolist(),
            pulleys=[],
            pulley_radius_m=[],
            pulley_axis_W=[],
            pulley_fixed_point_W=[],
            cable_mass_per_length_kg_per_m=[],
            drum_scale=[],
            length_offset_m=[],
        )

    @property
    def initial_pose(self) -> PoseConfig | None:
        """The robot file's initial_pose, or None if it gives none."""
        return self.config.initial_pose

    @staticmethod
    def from_config(config: RobotConfig, where: str = "robot") -> "Robot":
        return _plausible(_validate(config, where), where)

    def with_changes(self, **fields) -> "Robot":
        """A copy whose config has `fields` replaced, validated again."""
        return Robot.from_config(dataclasses.replace(self.config, **fields))

    def to_meta(self) -> dict:
        """The `robot` block of a run's meta.json."""
        return {
            "name": self.name,
            "exit_points_W": self.p_WA.tolist(),
            "anchor_points_P": self.p_PB.tolist(),
            "mass_kg": self.mass,
            "com_P": self.p_PScm.tolist(),
            "inertia_P_about_com": self.I_Scm_P.tolist(),
            "cable_EA_N": self.EA.tolist(),
            "cable_damping_Ns_per_m": self.damping.tolist(),
            "max_tension_N": self.max_tension,
            "platform_size_m": self.platform_size.tolist(),
            "winch": dataclasses.asdict(self.winch),
            "tension_sensor": dataclasses.asdict(self.tension_sensor),
            **self.as_built_fields(),
        }

    def as_built_fields(self) -> dict:
        """The robot-as-built fields in use, by their YAML names, for
        meta.json (none on the paper's model)."""
        fields = {}
        if self.has_pulleys or np.any(self.p_WF != self.p_WA):
            fields["pulley_radius_m"] = self.pulley_radius.tolist()
            fields["pulley_axis_W"] = self.pulley_axis_W.tolist()
            fields["pulley_fixed_point_W"] = self.p_WF.tolist()
        if self.has_sag:
            fields["cable_mass_per_length_kg_per_m"] = (
                self.cable_mass_per_length.tolist()
            )
        if np.any(self.drum_scale != 1.0) or np.any(self.length_offset != 0.0):
            fields["drum_scale"] = self.drum_scale.tolist()
            fields["length_offset_m"] = self.length_offset.tolist()
        return fields


def _array(value, shape, field: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected numbers of shape {shape}") from None
    if len(shape) != a.ndim or any(
        s not in (None, n) for s, n in zip(shape, a.shape, strict=False)
    ):
        want = "×".join("m" if s is None else str(s) for s in shape)
        got = "×".join(str(n) for n in a.shape) or "a scalar"
        raise ConfigError(f"{field}: expected shape {want}, got {got}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{field}: expected finite numbers, got NaN or infinity")
    return a


def _per_cable(value, m: int, field: str, positive: bool) -> np.ndarray:
    a = _array(value, (None,), field)
    if a.size == 1:
        a = np.full(m, a[0])
    elif a.size != m:
        raise ConfigError(f"{field}: expected 1 or {m} numbers, got {a.size}")
    if positive and np.any(a <= 0):
        raise ConfigError(f"{field}: expected positive values, got {a.min():g}")
    if not positive and np.any(a < 0):
        raise ConfigError(f"{field}: expected non-negative values, got {a.min():g}")
    return a


def _cables_of_nonzero_length(c: RobotConfig, p_WA, p_PB, where: str) -> None:
    """Refuses a cable whose exit point is its anchor point at the robot's
    initial_pose (validated first), if the robot gives one."""
    if c.initial_pose is None:
        return
    c.initial_pose.validate(f"{where}.initial_pose")
    X = pose_from_xyz_rxyz_deg(c.initial_pose.xyz, c.initial_pose.rxyz_deg)
    d = np.linalg.norm(X.translation() + p_PB @ X.rotation().matrix().T - p_WA, axis=1)
    for i in np.flatnonzero(d < 1e-6):
        raise ConfigError(
            f"{where}.anchor_points_P: cable {i + 1}'s anchor point is at its exit "
            f"point at initial_pose; expected a cable of non-zero length"
        )


def _validate(c: RobotConfig, where: str) -> Robot:
    if has_length(c.exit_points_W, 0):
        raise ConfigError(f"{where}.exit_points_W: expected at least 1 cable, got 0")
    p_WA = _array(c.exit_points_W, (None, 3), f"{where}.exit_points_W")
    m = p_WA.shape[0]
    p_PB = _array(c.anchor_points_P, (m, 3), f"{where}.anchor_points_P")
    _cables_of_nonzero_length(c, p_WA, p_PB, where)
    mass = positive_number(c.mass_kg, f"{where}.mass_kg")
    com = _array(c.com_P, (3,), f"{where}.com_P")
    inertia = _array(c.inertia_P_about_com, (3, 3), f"{where}.inertia_P_about_com")
    if not np.allclose(inertia, inertia.T, atol=1e-12, rtol=1e-9):
        raise ConfigError(f"{where}.inertia_P_about_com: expected a symmetric matrix")
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() <= 0:
        raise ConfigError(
            f"{where}.inertia_P_about_com: expected positive definite, smallest "
            f"eigenvalue is {eig.min():g}"
        )
    # A physical rigid body's principal moments obey the triangle inequality.
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        raise ConfigError(
            f"{where}.inertia_P_about_com: principal moments {eig.round(6).tolist()} "
            "break the triangle inequality; no rigid body has them"
        )
    EA = _per_cable(c.cable_EA_N, m, f"{where}.cable_EA_N", positive=True)
    damping = _per_cable(
        c.cable_damping_Ns_per_m, m, f"{where}.cable_damping_Ns_per_m", positive=False
    )
    max_tension = positive_number(c.max_tension_N, f"{where}.max_tension_N")
    size = _array(c.platform_size_m, (3,), f"{where}.platform_size_m")
    if np.any(size <= 0):
        raise ConfigError(f"{where}.platform_size_m: expected positive sizes")
    for i, pulley in enumerate(c.pulleys):
        pulley.validate(f"{where}.pulleys[{i}]", m)
    as_built = _as_built(c, p_WA, m, where)
    if c.plant_demo is not None:
        c.plant_demo.validate(f"{where}.plant_demo", m)
    c.winch.validate(f"{where}.winch")
    c.tension_sensor.validate(f"{where}.tension_sensor")
    return Robot(
        name=c.name,
        p_WA=p_WA,
        p_PB=p_PB,
        mass=mass,
        p_PScm=com,
        I_Scm_P=inertia,
        EA=EA,
        damping=damping,
        max_tension=max_tension,
        platform_size=size,
        winch=c.winch,
        tension_sensor=c.tension_sensor,
        config=c,
        **as_built,
    )


def _optional_per_cable(value, m, field, default, positive=False, signed=False):
    """A per-cable list of the robot as built: empty gives `default`; values
    > 0 if `positive`, any finite value if `signed`, else ≥ 0."""
    if has_length(value, 0):
        return np.full(m, float(default))
    if signed:
        a = _array(value, (None,), field)
        if a.size not in (1, m):
            raise ConfigError(f"{field}: expected 1 or {m} numbers, got {a.size}")
        return np.full(m, a[0]) if a.size == 1 else a
    return _per_cable(value, m, field, positive=positive)


def _optional_vectors(value, m, field, default) -> np.ndarray:
    """m × 3 (or one 3-vector for every cable); empty gives `default`."""
    if has_length(value, 0):
        return np.array(default, dtype=float)
    a = _array(value, (None, 3), field)
    if a.shape[0] == 1:
        a = np.tile(a, (m, 1))
    elif a.shape[0] != m:
        raise ConfigError(f"{field}: expected 1 or {m} vectors, got {a.shape[0]}")
    return a


def _as_built(c: RobotConfig, p_WA, m: int, where: str) -> dict:
    """The Robot arrays of the robot as built, from the per-cable fields or
    from `pulleys` (CASPR's form), refusing both at once."""
    fields = ("pulley_radius_m", "pulley_axis_W", "pulley_fixed_point_W")
    given = [f for f in fields if not has_length(getattr(c, f), 0)]
    radius = _optional_per_cable(c.pulley_radius_m, m, f"{where}.pulley_radius_m", 0.0)
    axis = _optional_vectors(
        c.pulley_axis_W, m, f"{where}.pulley_axis_W", np.tile([0.0, 0.0, 1.0], (m, 1))
    )
    p_WF = _optional_vectors(
        c.pulley_fixed_point_W, m, f"{where}.pulley_fixed_point_W", p_WA
    )
    if c.pulleys and given:
        raise ConfigError(
            f"{where}.pulleys: expected either pulleys or {', '.join(given)}, not both"
        )
    for pulley in c.pulleys:
        i = pulley.cable - 1
        if i >= m:
            continue  # refused by pulley.validate
        radius[i] = pulley.radius_m
        axis[i] = pulley.cable_entry_vector_W
        p_WF[i] = pulley.fixed_location_W
    if np.any(radius > 0) and "pulley_axis_W" not in given and not c.pulleys:
        raise ConfigError(
            f"{where}.pulley_axis_W: expected the swivel axes of the pulleys "
            "that pulley_radius_m gives (the way the cable travels as it "
            "enters each)"
        )
    norms = np.linalg.norm(axis, axis=1)
    if np.any(norms == 0):
        raise ConfigError(f"{where}.pulley_axis_W: expected non-zero vectors")
    drum = _optional_per_cable(c.drum_scale, m, f"{where}.drum_scale", 1.0, True)
    return dict(
        pulley_radius=radius,
        pulley_axis_W=axis / norms[:, None],
        p_WF=p_WF,
        cable_mass_per_length=_optional_per_cable(
            c.cable_mass_per_length_kg_per_m,
            m,
            f"{where}.cable_mass_per_length_kg_per_m",
            0.0,
        ),
        drum_scale=drum,
        length_offset=_optional_per_cable(
            c.length_offset_m, m, f"{where}.length_offset_m", 0.0, signed=True
        ),
    )


def reference_pose(robot: Robot):
    """The robot's initial_pose, or without one the plant demo's default
    start: level, under the middle of the exit points, halfway between the
    floor (z = 0, or the lowest exit point if lower) and the highest one."""
    if robot.initial_pose is not None:
        p = robot.initial_pose
        return pose_from_xyz_rxyz_deg(p.xyz, p.rxyz_deg)
    lo, hi = robot.p_WA.min(axis=0), robot.p_WA.max(axis=0)
    xy = (lo[:2] + hi[:2]) / 2
    z = (min(lo[2], 0.0) + hi[2]) / 2
    return pose_from_xyz_rxyz_deg([xy[0], xy[1], z], [0.0, 0.0, 0.0])


def _plausible(robot: Robot, where: str) -> Robot:
    """What the simulator can run (model/limits.py) on a robot whose fields
    are each valid: cables that can hold its weight, cable modes within the
    integrator's reach at reference_pose, and a warning line for an inertia
    far from its platform's box."""
    limits.holds_its_weight(robot.num_cables, robot.max_tension, robot.mass, where)
    X_WP = reference_pose(robot)
    pose = "initial_pose" if robot.initial_pose is not None else "the frame's middle"
    limits.cable_modes_in_reach(
        robot, X_WP.rotation().matrix(), X_WP.translation(), where, pose
    )
    warning = limits.inertia_plausibility(robot, where)
    if warning is not None:
        limits.warn_once(warning)
    return robot


def builtin_robots() -> list[str]:
    folder = resources.files("cdpr_drake") / "robots"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_robot_config(name_or_path: str = "acrobot") -> RobotConfig:
    """Loads a robot's YAML by built-in name or file path, or a CASPR model
    by `caspr:PATH[#CABLE_SET]` (unvalidated)."""
    if is_caspr_spec(name_or_path):
        # The XML's fields, loaded with the same form checks as a YAML file.
        text = yaml_dump(load_caspr_fields(name_or_path))
        return load_yaml(RobotConfig, text, "robot")
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return load_yaml_file(RobotConfig, name_or_path, "robot")
    builtin = resources.files("cdpr_drake") / "robots" / f"{name_or_path}.yaml"
    if not builtin.is_file():
        raise ConfigError(
            f"robot: expected a YAML file or one of {builtin_robots()}, "
            f"got {name_or_path!r}"
        )
    return load_yaml(RobotConfig, builtin.read_text(), "robot")


def load_robot(name_or_path: str = "acrobot") -> Robot:
    """Loads and validates a robot by built-in name or YAML file path."""
    return Robot.from_config(load_robot_config(name_or_path))
