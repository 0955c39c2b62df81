"""The tracking experiment's scenario, track and lap counter."""

import bisect
import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    is_real,
    non_negative_number,
    one_of,
    positive_number,
    whole_number,
)
from cdpr_drake.model import limits
from cdpr_drake.model.camera import PoseConfig, pose_config
from cdpr_drake.model.kinematics import static_tensions
from cdpr_drake.model.scenario import Scenario, load_with_overrides

TRACK_SHAPES = ("ellipse", "rounded_rectangle")

# The signal stream's in-memory buffer holds this many rows at most.
MAX_CHUNK_ROWS = 100_000


@dataclasses.dataclass
class TrackConfig:
    """The closed track of the robot's tag, on a horizontal plane.

    shape: "ellipse" (semi_axes_m = its semi-axes along W x, y) or
      "rounded_rectangle" (semi_axes_m = its half-sizes, corner_radius_m).
    height_m: the tag's height above the floor (the top of the robot).
    speed_m_per_s: the robot's constant speed along the track (the tag's).
    yaw_deg: the tag's constant yaw about W z (a holonomic robot).
    start_phase: where the robot starts, as a fraction of a lap from the
      point of largest x; the robot runs counter-clockwise seen from above.
    """

    shape: str = "ellipse"
    center_xy: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    semi_axes_m: list[float] = dataclasses.field(default_factory=lambda: [0.15, 0.1])
    corner_radius_m: float = 0.05
    height_m: float = 0.05
    speed_m_per_s: float = 0.05
    yaw_deg: float = 0.0
    start_phase: float = 0.0

    def validate(self, where: str = "track") -> None:
        """Refuses a bad shape or size, naming the field."""
        one_of(self.shape, TRACK_SHAPES, f"{where}.shape")
        if len(self.center_xy) != 2 or len(self.semi_axes_m) != 2:
            raise ConfigError(
                f"{where}.center_xy, {where}.semi_axes_m: expected 2 numbers"
            )
        for i, x in enumerate(self.center_xy):
            finite_number(x, f"{where}.center_xy[{i}]")
        if not all(is_real(a) and a > 0 and math.isfinite(a) for a in self.semi_axes_m):
            raise ConfigError(
                f"{where}.semi_axes_m: expected positive, got {self.semi_axes_m}"
            )
        if self.shape == "rounded_rectangle" and not (
            0 < self.corner_radius_m <= min(self.semi_axes_m)
        ):
            raise ConfigError(
                f"{where}.corner_radius_m: expected in (0, {min(self.semi_axes_m)}], "
                f"got {self.corner_radius_m}"
            )
        finite_number(self.height_m, f"{where}.height_m")
        positive_number(self.speed_m_per_s, f"{where}.speed_m_per_s")
        finite_number(self.yaw_deg, f"{where}.yaw_deg")
        finite_number(self.start_phase, f"{where}.start_phase")


@dataclasses.dataclass
class FixedTagConfig:
    """The known tag on the floor that corrects the pose estimate."""

    enabled: bool = True
    tag_id: int = 1
    X_WT: PoseConfig = dataclasses.field(default_factory=PoseConfig)
    # Corrections only from detections at least this far inside the image,
    # where the corners are whole (a real detector's margin).
    margin_px: float = 10.0

    def validate(self, where: str = "fixed_tag") -> None:
        """Refuses a bad id, pose or margin, naming the field. Its id against
        the robot's tag is TrackingScenario's check."""
        limits.tag_id(self.tag_id, f"{where}.tag_id")
        self.X_WT.validate(f"{where}.X_WT")
        non_negative_number(self.margin_px, f"{where}.margin_px")


@dataclasses.dataclass
class TrackingScenario(Scenario):
    """Scenario plus the track, the fixed tag and the tracking end rules.

    The run ends after `laps` laps (None: no limit) or duration_s, whichever
    comes first. initial_pose and desired_pose are derived (`resolved`): the
    platform pose that puts the robot's tag at X_CdT at the start.
    """

    laps: int | None = 700
    track: TrackConfig = dataclasses.field(default_factory=TrackConfig)
    fixed_tag: FixedTagConfig = dataclasses.field(default_factory=FixedTagConfig)
    # Fail when Π > 0 (eq. 10) is lost for longer than this, checked every
    # stability_check_period_s.
    stability_lost_timeout_s: float = 2.0
    stability_check_period_s: float = 0.2
    # Fail when a true tension exceeds this (None: the robot's max_tension_N).
    tension_limit_N: float | None = None
    # Rows per signal chunk on disk (and the in-memory buffer's size).
    chunk_rows: int = 1000
    # The estimator's initial error, m in W (0: it starts at the true start
    # pose of the nominal model), to test how the known tag removes it.
    initial_estimate_error_m: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )

    def resolved(self) -> "TrackingScenario":
        """A copy with the derived fields set: initial_pose (the platform pose
        that sees the robot's tag at X_CdT at the start, nominal mount),
        desired_pose (the same, for reports) and duration_s capped by laps."""
        # What the derivation reads must be valid before it is used.
        self._validate_tracking_fields()
        self.camera.validate("camera")
        if self.camera.X_CdT is None:
            raise ConfigError(
                "camera.X_CdT: expected the robot's tag pose in the camera at the "
                "start of the track, from which tracking derives initial_pose "
                "(the built-in tracking scenario sets it)"
            )
        track = Track(self.track)
        X_WP0 = follow_pose(
            track.X_WT(0.0), self.camera.X_CdT_transform(), self.camera.X_PC_transform()
        )
        pose = pose_config(X_WP0)
        duration = self.duration_s
        if self.laps is not None:
            # Two control periods past the last lap's end, so that the
            # monitor's check (once a period) sees it.
            duration = min(
                duration, track.time_of_laps(self.laps) + 2.0 / self.control_rate_hz
            )
        return dataclasses.replace(
            self,
            initial_pose=pose,
            desired_pose=dataclasses.replace(pose),
            duration_s=duration,
        )

    def validate(self) -> None:
        """Scenario.validate, then the tracking fields on their own and the
        checks that relate them to the rest."""
        super().validate()
        self._validate_tracking_fields()
        # What the tracking diagram does not build is refused here.
        if self.camera.mode != "geometric":
            raise ConfigError(
                "camera.mode: tracking supports 'geometric' only (the rendered "
                "camera has no moving tag)"
            )
        if self.servo.law != "2.5d":
            # Its online Π and its streamed features are the 2½D ones.
            raise ConfigError(
                f"servo.law: tracking supports '2.5d' only, got {self.servo.law!r}"
            )
        if self.fixed_tag.tag_id == self.camera.tag_id:
            raise ConfigError(
                f"fixed_tag.tag_id: expected an id other than the robot's tag "
                f"({self.camera.tag_id}), got {self.fixed_tag.tag_id}"
            )

    def _validate_tracking_fields(self) -> None:
        """The fields tracking adds, each on its own."""
        if self.laps is not None:
            whole_number(self.laps, "laps", minimum=1)
        self.track.validate("track")
        self.fixed_tag.validate("fixed_tag")
        positive_number(self.stability_lost_timeout_s, "stability_lost_timeout_s")
        period = positive_number(
            self.stability_check_period_s, "stability_check_period_s"
        )
        if period < 1.0 / limits.MAX_CONTROL_RATE_HZ:
            raise ConfigError(
                f"stability_check_period_s: expected at least "
                f"{1.0 / limits.MAX_CONTROL_RATE_HZ:g} s (a Python check a "
                f"period, at most as often as the control), got {period!r}"
            )
        if self.tension_limit_N is not None:
            positive_number(self.tension_limit_N, "tension_limit_N")
        rows = whole_number(self.chunk_rows, "chunk_rows", minimum=1)
        if rows > MAX_CHUNK_ROWS:
            raise ConfigError(
                f"chunk_rows: expected at most {MAX_CHUNK_ROWS} (the buffer is "
                f"allocated whole, 8 bytes a logged value), got {rows}"
            )
        e = self.initial_estimate_error_m
        if len(e) != 3:
            raise ConfigError("initial_estimate_error_m: expected 3 numbers")
        for i, x in enumerate(e):
            finite_number(x, f"initial_estimate_error_m[{i}]")


def load_tracking_scenario(name_or_path: str = "tracking", overrides=()):
    """The built-in `tracking` scenario (or a YAML file) with overrides, as
    scenario.load_scenario but typed as TrackingScenario, resolved."""
    scenario = load_with_overrides(TrackingScenario, name_or_path, overrides)
    scenario = scenario.resolved()
    scenario.validate()
    return scenario


class Track:
    """The track as a curve parametrised by arc length, and the robot's
    motion on it at constant speed.

    The curve is sampled densely (`samples` points) and interpolated linearly
    in arc length: the chord error is below 0.1 µm for the default track.
    """

    def __init__(self, config: TrackConfig, samples: int = 4096):
        self.config = config
        cx, cy = config.center_xy
        a, b = config.semi_axes_m
        u = np.linspace(0.0, 2.0 * np.pi, samples + 1)
        if config.shape == "ellipse":
            xy = np.stack([a * np.cos(u), b * np.sin(u)], axis=1)
        else:
            xy = _rounded_rectangle(a, b, config.corner_radius_m, u)
        self._xy = xy + [cx, cy]
        seg = np.linalg.norm(np.diff(self._xy, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self.perimeter = float(self._s[-1])
        self._s_list, self._xy_list = self._s.tolist(), self._xy.tolist()
        self.speed = float(config.speed_m_per_s)
        self.lap_period = self.perimeter / self.speed
        self._R_WT = RollPitchYaw(
            0.0, 0.0, math.radians(config.yaw_deg)
        ).ToRotationMatrix()

    def phase(self, t: float) -> float:
        """Laps travelled since the start of the track at time t (a real
        number: its integer part counts whole laps)."""
        return self.config.start_phase + self.speed * t / self.perimeter

    def time_of_laps(self, laps: float) -> float:
        """The time at which `laps` laps from the start have been run."""
        return laps * self.lap_period

    def point(self, phase: float) -> np.ndarray:
        """p_WT (3) at a track phase: linear between the track's points
        (np.interp's formula, on floats: the tag moves at every camera
        frame, where two np.interp calls cost more than the rest)."""
        s = (float(phase) % 1.0) * self.perimeter
        knots, xy = self._s_list, self._xy_list
        j = min(max(bisect.bisect_right(knots, s) - 1, 0), len(knots) - 2)
        s0, s1 = knots[j], knots[j + 1]
        (x0, y0), (x1, y1) = xy[j], xy[j + 1]
        f = (s - s0) / (s1 - s0) if s1 > s0 else 0.0
        return np.array([x0 + f * (x1 - x0), y0 + f * (y1 - y0), self.config.height_m])

    def X_WT(self, t: float) -> RigidTransform:
        """The tag's pose at time t."""
        return RigidTransform(self._R_WT, self.point(self.phase(t)))


def _rounded_rectangle(a, b, r, u):
    """Points of a rounded rectangle of half-sizes a, b and corner radius r,
    by the angle u of a ray from the centre (the curve is star-shaped): the
    points at distance r from the rectangle of half-sizes a − r, b − r,
    found by bisection along each ray."""
    c, s = np.cos(u), np.sin(u)
    lo, hi = np.zeros_like(u), np.full_like(u, a + b)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        dx = np.maximum(np.abs(mid * c) - (a - r), 0.0)
        dy = np.maximum(np.abs(mid * s) - (b - r), 0.0)
        inside = dx * dx + dy * dy < r * r
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return np.stack([lo * c, lo * s], axis=1)


class LapCounter:
    """Counts whole laps from a sequence of track phases (Track.phase):
    a lap is completed each time the phase passes the next whole number
    after the start."""

    def __init__(self, start_phase: float = 0.0):
        self._next = math.floor(start_phase) + 1
        self.laps = 0

    def update(self, phase: float) -> int:
        """Feeds a phase; returns the number of laps completed by it (0, 1,
        or more if it jumped)."""
        done = 0
        while phase >= self._next:
            self._next += 1
            self.laps += 1
            done += 1
        return done


def follow_pose(
    X_WT: RigidTransform, X_CdT: RigidTransform, X_PC: RigidTransform
) -> RigidTransform:
    """The platform pose that sees the tag X_WT at X_CdT: X_WT · X_CdT⁻¹ · X_PC⁻¹."""
    return X_WT @ X_CdT.inverse() @ X_PC.inverse()


def path_tensions(scenario: TrackingScenario, robot, samples: int = 72):
    """The largest smallest static tension along the platform's path (the
    follow pose of each track point), by kinematics.static_tensions; None
    where the cables cannot hold it with τ ≥ 0."""
    track = Track(scenario.track)
    X_CdT = scenario.camera.X_CdT_transform()
    X_PC = scenario.camera.X_PC_transform()
    out = []
    for k in range(samples):
        X_WP = follow_pose(
            RigidTransform(track._R_WT, track.point(k / samples)), X_CdT, X_PC
        )
        tau = static_tensions(robot, X_WP, tau_min=0.0)
        out.append(None if tau is None else float(tau.min()))
    return out
