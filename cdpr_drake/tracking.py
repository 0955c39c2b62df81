"""Tracking a mobile robot for hours (paper Sec. IV-D).

A mobile robot carries the servoed tag (id 0) round a closed track on the
floor at a constant speed that the controller does not know; the 2½D VS task
(eq. 2) keeps that tag at its desired pose X_CdT in the camera, so the
platform follows it. A second, fixed tag (id 1) of known pose X_WT2 lies on
the floor beside the track; whenever the camera sees it, the pose estimate is
replaced by

    X̂_WP = X_WT2 · X_CT2⁻¹ · X̂_PC⁻¹                   (known-tag correction)

with the measured X_CT2 and the nominal mount X̂_PC (PoseEstimator's
correction input). Laps are counted from the track phase of the robot.

The diagram reuses the blocks of Fig. 4 (closed_loop.py) and replaces the
camera by `TwoTagCamera`, whose servoed tag pose is an input. Geometric mode
only (both tags projected). The robot is holonomic: it keeps its heading, as
a platform that turned with a car-like robot would have to spin 360° a lap.

Signals go to disk in chunks (streamlog.py) at log_rate_hz (5 Hz by default),
per-lap statistics to DIR/laps.json as laps complete, and the outcome to
DIR/metrics.json and DIR/meta.json.
"""

import dataclasses
import math
import time
import traceback
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import Adder

from cdpr_drake.camera import (
    CameraConfig,
    PoseConfig,
    project_tag_corners,
    tag_in_view,
)
from cdpr_drake.closed_loop import (
    FailureChecks,
    StabilityMonitor,
    _pose_config,
    desired_features,
    initial_lengths,
    settled_state,
)
from cdpr_drake.control import (
    Adjoint,
    CableJacobian,
    PoseEstimator,
    VisualServoLaw,
)
from cdpr_drake.errors import ConfigError
from cdpr_drake.feature_extraction import FeatureExtraction
from cdpr_drake.kinematics import (
    GRAVITY_W,
    static_tensions,
)
from cdpr_drake.leaf_system import DiscreteLeafSystem
from cdpr_drake.plant import CablePlant
from cdpr_drake.runlog import (
    RunDirectory,
    advance,
    interrupt_reason,
    interrupt_signal,
    signals_ignored,
    sigterm_interrupts,
    write_json,
)
from cdpr_drake.scenario import Models, Scenario, make_models
from cdpr_drake.sensors import TensionSensors
from cdpr_drake.streamlog import StreamLogger
from cdpr_drake.tca import TensionCorrection
from cdpr_drake.winches import Winches, add_cable_length_feed

# --- configuration -----------------------------------------------------------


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


@dataclasses.dataclass
class FixedTagConfig:
    """The known tag on the floor that corrects the pose estimate."""

    enabled: bool = True
    tag_id: int = 1
    X_WT: PoseConfig = dataclasses.field(default_factory=PoseConfig)
    # Corrections only from detections at least this far inside the image,
    # where the corners are whole (a real detector's margin).
    margin_px: float = 10.0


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
        self._validate_tracking()
        track = Track(self.track)
        X_WP0 = follow_pose(
            track.X_WT(0.0), self.camera.X_CdT_transform(), self.camera.X_PC_transform()
        )
        pose = _pose_config(X_WP0)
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
        self._validate_tracking()
        super().validate()

    def _validate_tracking(self) -> None:
        t = self.track
        if t.shape not in ("ellipse", "rounded_rectangle"):
            raise ConfigError(
                "track.shape: expected 'ellipse' or 'rounded_rectangle', got "
                f"{t.shape!r}"
            )
        if len(t.center_xy) != 2 or len(t.semi_axes_m) != 2:
            raise ConfigError("track.center_xy, track.semi_axes_m: expected 2 numbers")
        if not all(a > 0 and math.isfinite(a) for a in t.semi_axes_m):
            raise ConfigError(
                f"track.semi_axes_m: expected positive, got {t.semi_axes_m}"
            )
        if t.shape == "rounded_rectangle" and not (
            0 < t.corner_radius_m <= min(t.semi_axes_m)
        ):
            raise ConfigError(
                f"track.corner_radius_m: expected in (0, {min(t.semi_axes_m)}], got "
                f"{t.corner_radius_m}"
            )
        if not (t.speed_m_per_s > 0 and math.isfinite(t.speed_m_per_s)):
            raise ConfigError(
                "track.speed_m_per_s: expected a positive number, got "
                f"{t.speed_m_per_s}"
            )
        if self.laps is not None and (isinstance(self.laps, bool) or self.laps < 1):
            raise ConfigError(f"laps: expected a whole number ≥ 1, got {self.laps}")
        if self.camera.mode != "geometric":
            raise ConfigError(
                "camera.mode: tracking supports 'geometric' only (the rendered "
                "camera has no moving tag)"
            )
        if self.fixed_tag.tag_id == self.camera.tag_id:
            raise ConfigError(
                f"fixed_tag.tag_id: expected an id other than the robot's tag "
                f"({self.camera.tag_id}), got {self.fixed_tag.tag_id}"
            )
        for name in ("stability_lost_timeout_s", "stability_check_period_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name}: expected a positive number")
        if len(self.initial_estimate_error_m) != 3:
            raise ConfigError("initial_estimate_error_m: expected 3 numbers")
        if self.tension_limit_N is not None and not self.tension_limit_N > 0:
            raise ConfigError("tension_limit_N: expected a positive number")


def load_tracking_scenario(name_or_path: str = "tracking", overrides=()):
    """The built-in `tracking` scenario (or a YAML file) with overrides, as
    scenario.load_scenario but typed as TrackingScenario, resolved."""
    from cdpr_drake.config import load_yaml
    from cdpr_drake.scenario import _scenario_text

    scenario = load_yaml(TrackingScenario, _scenario_text(name_or_path), "scenario")
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set: expected key=value, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        text = ""
        for depth, part in enumerate(key.split(".")):
            text += "  " * depth + f"{part}:" + ("\n" if depth < key.count(".") else "")
        scenario = load_yaml(
            TrackingScenario, f"{text} {value}\n", "scenario", defaults=scenario
        )
    scenario = scenario.resolved()
    scenario.validate()
    return scenario


# --- the track and the lap counter -------------------------------------------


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
        """p_WT (3) at a track phase."""
        s = (phase % 1.0) * self.perimeter
        x = np.interp(s, self._s, self._xy[:, 0])
        y = np.interp(s, self._s, self._xy[:, 1])
        return np.array([x, y, self.config.height_m])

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


# --- the blocks of the tracking diagram --------------------------------------


class MobileRobot(DiscreteLeafSystem):
    """The robot that carries the tag round the track; a function of time.

    Output ports:
      X_WT (abstract RigidTransform): the tag's pose.
      p_WT (3): its position.
      track_phase (1): laps run since the start (Track.phase).
    """

    def __init__(self, track: Track):
        super().__init__()
        self.track = track
        self.X_WT_output = self.DeclareAbstractOutputPort(
            "X_WT",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, v: v.set_value(track.X_WT(c.get_time())),
            {self.time_ticket()},
        )
        self.p_WT_output = self.DeclareVectorOutputPort(
            "p_WT",
            3,
            lambda c, o: o.SetFromVector(track.point(track.phase(c.get_time()))),
            {self.time_ticket()},
        )
        self.track_phase_output = self.DeclareVectorOutputPort(
            "track_phase",
            1,
            lambda c, o: o.SetAtIndex(0, track.phase(c.get_time())),
            {self.time_ticket()},
        )


class TwoTagCamera(DiscreteLeafSystem):
    """The geometric camera of camera.GeometricCamera, with the servoed tag
    moving (its pose an input) and a fixed tag of another id.

    Input ports:
      X_WP (abstract RigidTransform): the true platform pose.
      X_WT (abstract RigidTransform): the robot's tag pose.
    Output ports (from the held frame, no direct feedthrough):
      corners_px (8), visible (1): the robot's tag, as GeometricCamera.
      fixed_corners_px (8), fixed_visible (1): the fixed tag (X_WT2), visible
        only at least `fixed_margin_px` inside the image; always 0 without it.

    Rate: a frame at t = k · period and at initialisation, by an unrestricted
    update (applied before the discrete updates of the same instant).
    Equation: X_CTi = (X_WP · X_PC)⁻¹ · X_WTi, pinhole projection of the four
    corners, N(0, σ²) pixel noise seeded by (seed, k, tag). The distinct ids
    make the two detections distinguishable, as a real detector's ids do.
    """

    def __init__(
        self, config: CameraConfig, X_WT2: RigidTransform | None, fixed_margin_px=0.0
    ):
        super().__init__()
        config.validate()
        self._X_PC = config.X_PC_transform()
        self._X_WT2 = X_WT2
        self._margin2 = float(fixed_margin_px)
        self._K = config.K()
        self._size = (config.intrinsics.width, config.intrinsics.height)
        self._tag_size = config.tag_size_m
        self._sigma = config.pixel_noise_std_px
        self._seed = config.seed
        self._period = config.period_s
        rt = AbstractValue.Make(RigidTransform())
        self.X_WP_input = self.DeclareAbstractInputPort("X_WP", rt)
        self.X_WT_input = self.DeclareAbstractInputPort("X_WT", rt.Clone())
        # State: [corners (8), visible, fixed corners (8), fixed visible].
        self._state = self.DeclareDiscreteState(18)
        ticket = {self.discrete_state_ticket(self._state)}

        def out(name, sl):
            def calc(context, output):
                output.SetFromVector(
                    context.get_discrete_state(self._state).value()[sl]
                )

            return self.DeclareVectorOutputPort(name, sl.stop - sl.start, calc, ticket)

        self.corners_output = out("corners_px", slice(0, 8))
        self.visible_output = out("visible", slice(8, 9))
        self.fixed_corners_output = out("fixed_corners_px", slice(9, 17))
        self.fixed_visible_output = out("fixed_visible", slice(17, 18))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def X_CT(self, X_WP: RigidTransform, X_WT: RigidTransform) -> RigidTransform:
        return (X_WP @ self._X_PC).inverse() @ X_WT

    def _frame(self, X_CT, margin, k, tag):
        """(corners (8), True) if visible, else None."""
        if not tag_in_view(X_CT, self._K, *self._size, self._tag_size, margin):
            return None
        uv, _ = project_tag_corners(X_CT, self._K, self._tag_size)
        if self._sigma > 0:
            rng = np.random.default_rng([self._seed, k, tag])
            uv = uv + rng.normal(0.0, self._sigma, uv.shape)
        return uv.reshape(-1)

    def _update(self, context, state):
        X_WP = self.X_WP_input.Eval(context)
        k = int(round(context.get_time() / self._period))
        x = state.get_mutable_discrete_state().get_mutable_vector(self._state)
        v = x.value().copy()
        uv = self._frame(self.X_CT(X_WP, self.X_WT_input.Eval(context)), 0.0, k, 0)
        if uv is None:
            v[8] = 0.0  # the last corners are held
        else:
            v[0:8], v[8] = uv, 1.0
        uv2 = None
        if self._X_WT2 is not None:
            uv2 = self._frame(self.X_CT(X_WP, self._X_WT2), self._margin2, k, 1)
        if uv2 is None:
            v[17] = 0.0
        else:
            v[9:17], v[17] = uv2, 1.0
        x.SetFromVector(v)


class KnownTagCorrection(DiscreteLeafSystem):
    """The pose correction from the fixed tag of known pose.

    Input ports:
      X_CT2 (abstract RigidTransform): the fixed tag in the camera (measured,
        FeatureExtraction of tag 2).
      visible (1): 1.0 if the fixed tag was detected in the last frame.
    Output ports (direct feedthrough; the inputs are held by the extraction):
      X_WP_correction (abstract RigidTransform): X_WT2 · X_CT2⁻¹ · X̂_PC⁻¹.
      correction_valid (1): the visible flag.
    """

    def __init__(self, X_WT2: RigidTransform, X_PC: RigidTransform):
        super().__init__()
        self._X_WT2 = X_WT2
        self._X_CP = X_PC.inverse()
        self.X_CT2_input = self.DeclareAbstractInputPort(
            "X_CT2", AbstractValue.Make(RigidTransform())
        )
        self.visible_input = self.DeclareVectorInputPort("visible", 1)
        self.X_WP_correction_output = self.DeclareAbstractOutputPort(
            "X_WP_correction",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_WP,
            {self.input_port_ticket(self.X_CT2_input.get_index())},
        )
        self.correction_valid_output = self.DeclareVectorOutputPort(
            "correction_valid",
            1,
            lambda c, o: o.SetFromVector(self.visible_input.Eval(c)),
            {self.input_port_ticket(self.visible_input.get_index())},
        )

    def correction(self, X_CT2: RigidTransform) -> RigidTransform:
        return self._X_WT2 @ X_CT2.inverse() @ self._X_CP

    def _calc_X_WP(self, context, output):
        output.set_value(self.correction(self.X_CT2_input.Eval(context)))


# --- the diagram -------------------------------------------------------------


@dataclasses.dataclass
class TrackingHandles:
    """The systems that callers of make_tracking_diagram read."""

    plant: CablePlant
    winches: Winches
    sensors: TensionSensors
    robot: MobileRobot
    camera: TwoTagCamera
    feature_extraction: FeatureExtraction
    fixed_extraction: FeatureExtraction | None
    correction: KnownTagCorrection | None
    law: VisualServoLaw
    estimator: PoseEstimator
    tca: TensionCorrection
    monitor: StabilityMonitor
    logger: StreamLogger | None
    models: Models
    track: Track
    s_desired: np.ndarray
    initial_lengths: np.ndarray


def make_tracking_diagram(
    scenario: TrackingScenario, models: Models | None = None, signals_dir=None
):
    """Builds the tracking diagram (Fig. 4 with the robot, the two-tag camera
    and the known-tag correction). Returns (diagram, TrackingHandles). With
    signals_dir, a StreamLogger writes the signals there in chunks."""
    scenario = scenario.resolved()
    scenario.validate()
    models = models or make_models(scenario)
    robot, nominal = models.true_robot, models.nominal_robot
    m = robot.num_cables
    T, latency = scenario.control_period, scenario.latency_s
    X_WP0 = scenario.initial_pose.to_rigid_transform("initial_pose")
    lengths0 = initial_lengths(scenario, robot)
    s_star = desired_features(scenario)
    dp_WP0_hat = np.asarray(scenario.initial_estimate_error_m, dtype=float)
    track = Track(scenario.track)
    fixed = scenario.fixed_tag
    X_WT2 = fixed.X_WT.to_rigid_transform("fixed_tag.X_WT") if fixed.enabled else None

    true_camera = dataclasses.replace(scenario.camera, period_s=T)
    true_camera.X_PC = _pose_config(models.true_X_PC)
    if scenario.ideal:
        true_camera.pixel_noise_std_px = 0.0
    nominal_camera = dataclasses.replace(scenario.camera, period_s=T)

    b = DiagramBuilder()
    plant = b.AddNamedSystem("CablePlant", CablePlant(robot))
    winches = b.AddNamedSystem(
        "Winches", Winches.from_robot(robot, initial_lengths=lengths0)
    )
    sensors = b.AddNamedSystem(
        "TensionSensors",
        TensionSensors.from_robot(
            robot, period=scenario.tca_period, seed=scenario.seed, ideal=scenario.ideal
        ),
    )
    mobile = b.AddNamedSystem("MobileRobot", MobileRobot(track))
    camera = b.AddNamedSystem(
        "Camera", TwoTagCamera(true_camera, X_WT2, fixed_margin_px=fixed.margin_px)
    )
    b.Connect(plant.X_WP_output, camera.X_WP_input)
    b.Connect(mobile.X_WT_output, camera.X_WT_input)
    features = b.AddNamedSystem(
        "FeatureExtraction",
        FeatureExtraction(nominal_camera, source="corners", offset=latency / 2),
    )
    b.Connect(camera.corners_output, features.corners_input)
    b.Connect(camera.visible_output, features.corners_visible_input)
    law = b.AddNamedSystem(
        "VisualServoLaw",
        VisualServoLaw(T, scenario.lambda_gain, s_star, scenario.adaptive, latency),
    )
    adjoint = b.AddNamedSystem("Adjoint", Adjoint(models.nominal_X_PC))
    jac = b.AddNamedSystem("CableJacobian", CableJacobian(nominal))
    estimator = b.AddNamedSystem(
        "PoseEstimator",
        PoseEstimator(
            T,
            RigidTransform(X_WP0.rotation(), X_WP0.translation() + dp_WP0_hat),
            with_correction=fixed.enabled,
            offset=latency,
        ),
    )
    fixed_features = correction = None
    if fixed.enabled:
        fixed_camera = dataclasses.replace(nominal_camera, tag_id=fixed.tag_id)
        fixed_features = b.AddNamedSystem(
            "FixedTagExtraction",
            FeatureExtraction(fixed_camera, source="corners", offset=latency / 2),
        )
        b.Connect(camera.fixed_corners_output, fixed_features.corners_input)
        b.Connect(camera.fixed_visible_output, fixed_features.corners_visible_input)
        correction = b.AddNamedSystem(
            "KnownTagCorrection", KnownTagCorrection(X_WT2, models.nominal_X_PC)
        )
        b.Connect(fixed_features.X_CT_output, correction.X_CT2_input)
        b.Connect(fixed_features.visible_output, correction.visible_input)
        b.Connect(correction.X_WP_correction_output, estimator.X_WP_correction_input)
        b.Connect(correction.correction_valid_output, estimator.correction_valid_input)
    tca = b.AddNamedSystem(
        "TensionCorrection",
        TensionCorrection(
            scenario.tca_period,
            m,
            scenario.tca.tau_threshold_N,
            scenario.tca.k_c,
            enabled=scenario.tca.enabled,
            offset=latency / 2,
        ),
    )
    adder = b.AddNamedSystem("VS+TCA", Adder(2, m))
    monitor = b.AddNamedSystem(
        "StabilityMonitor", StabilityMonitor(models, scenario, moving_tag=True)
    )
    for name in ("features", "depth", "theta_u_CdC", "visible"):
        b.Connect(features.GetOutputPort(name), law.GetInputPort(name))
    b.Connect(law.V_C_C_output, adjoint.V_C_C_input)
    b.Connect(adjoint.V_P_P_output, jac.V_P_P_input)
    b.Connect(adjoint.V_P_P_output, estimator.V_P_P_input)
    b.Connect(estimator.X_WP_hat_output, jac.X_WP_hat_input)
    b.Connect(plant.tension_output, sensors.tension_true_input)
    b.Connect(sensors.tension_measured_output, tca.tension_measured_input)
    b.Connect(jac.cable_velocity_output, adder.get_input_port(0))
    b.Connect(tca.cable_velocity_correction_output, adder.get_input_port(1))
    b.Connect(adder.get_output_port(), winches.cable_velocity_command_input)
    b.Connect(add_cable_length_feed(b, winches), plant.cable_length_input)
    b.Connect(plant.X_WP_output, monitor.X_WP_input)
    b.Connect(estimator.X_WP_hat_output, monitor.X_WP_hat_input)
    b.Connect(mobile.X_WT_output, monitor.X_WT_input)
    for name in ("features", "depth", "theta_u_CdC"):
        b.Connect(features.GetOutputPort(name), monitor.GetInputPort(name))
    b.Connect(sensors.tension_measured_output, monitor.tension_measured_input)

    logger = None
    if signals_dir is not None:
        ports = {
            "state": plant.state_output,
            "cable_length": winches.cable_length_output,
            "tension_true": plant.tension_output,
            "tension_measured": sensors.tension_measured_output,
            "cable_velocity_tca": tca.cable_velocity_correction_output,
            "p_WP_hat": estimator.p_WP_hat_output,
            "quat_WP_hat": estimator.quat_WP_hat_output,
            "features": features.features_output,
            "image_point": features.image_point_output,
            "target_visible": features.visible_output,
            "p_WT": mobile.p_WT_output,
            "track_phase": mobile.track_phase_output,
            "stability": monitor.stability_output,
        }
        if fixed_features is not None:
            ports["fixed_tag_visible"] = fixed_features.visible_output
        logger = b.AddNamedSystem(
            "StreamLogger",
            StreamLogger(
                {k: p.size() for k, p in ports.items()},
                scenario.log_period,
                signals_dir,
                chunk_rows=scenario.chunk_rows,
            ),
        )
        for k, p in ports.items():
            b.Connect(p, logger.inputs[k])

    diagram = b.Build()
    diagram.set_name("Tracking")
    return diagram, TrackingHandles(
        plant=plant,
        winches=winches,
        sensors=sensors,
        robot=mobile,
        camera=camera,
        feature_extraction=features,
        fixed_extraction=fixed_features,
        correction=correction,
        law=law,
        estimator=estimator,
        tca=tca,
        monitor=monitor,
        logger=logger,
        models=models,
        track=track,
        s_desired=s_star,
        initial_lengths=lengths0,
    )


# --- the run: lap statistics, failures, outcome ------------------------------


def _rotation_angle(R) -> float:
    c = (np.trace(R) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, c)))


class _LapStatistics:
    """Running statistics of one lap, sampled at the control period."""

    def __init__(self, lap: int, t0: float, lengths, tensions):
        self.lap, self.t0 = lap, t0
        self.start_lengths = np.asarray(lengths).tolist()
        self.start_tensions = np.asarray(tensions).tolist()
        self.n = 0
        self.min_tension = math.inf
        self.max_tension = 0.0
        self.max_slack = 0
        self.slack_samples = 0
        self.est_pos, self.est_pos_max, self.est_ang_max = 0.0, 0.0, 0.0
        self.track_px, self.track_px_max, self.e_max = 0.0, 0.0, 0.0
        self.corrections = 0
        self.stab_checks, self.stab_lost, self.min_eig = 0, 0, math.inf

    def add(self, tau, n_slack, e_pos, e_ang, e_px, e_norm, corrected):
        self.n += 1
        self.min_tension = min(self.min_tension, float(np.min(tau)))
        self.max_tension = max(self.max_tension, float(np.max(tau)))
        self.max_slack = max(self.max_slack, n_slack)
        self.slack_samples += n_slack > 0
        self.est_pos += e_pos
        self.est_pos_max = max(self.est_pos_max, e_pos)
        self.est_ang_max = max(self.est_ang_max, e_ang)
        self.track_px += e_px
        self.track_px_max = max(self.track_px_max, e_px)
        self.e_max = max(self.e_max, e_norm)
        self.corrections += bool(corrected)

    def add_stability(self, min_eig):
        self.stab_checks += 1
        self.stab_lost += not min_eig > 0.0
        self.min_eig = min(self.min_eig, min_eig)

    def summary(self, t1: float, complete: bool) -> dict:
        n = max(self.n, 1)
        return {
            "lap": self.lap,
            "complete": complete,
            "t_start_s": self.t0,
            "t_end_s": t1,
            "min_tension_N": self.min_tension if self.n else None,
            "max_tension_N": self.max_tension if self.n else None,
            "max_slack_cables": self.max_slack,
            "slack_time_fraction": self.slack_samples / n,
            "pose_error_mean_m": self.est_pos / n,
            "pose_error_max_m": self.est_pos_max,
            "pose_error_max_deg": math.degrees(self.est_ang_max),
            "tracking_error_mean_px": self.track_px / n,
            "tracking_error_max_px": self.track_px_max,
            "feature_error_max": self.e_max,
            "corrections": self.corrections,
            "stability_lost_fraction": (
                self.stab_lost / self.stab_checks if self.stab_checks else None
            ),
            "stability_min_eig": self.min_eig if self.stab_checks else None,
            "start_cable_length_m": self.start_lengths,
            "start_tension_N": self.start_tensions,
        }


class _TrackingEnding:
    """The Simulator monitor of a tracking run: lap statistics, lap counting
    and the failures (target out of view, Π > 0 lost too long, a tension
    over the limit, a non-finite or runaway platform). Checks once per
    control period; Π every stability_check_period_s."""

    def __init__(self, scenario: TrackingScenario, h: TrackingHandles, diagram, on_lap):
        self.s, self.h, self.diagram, self.on_lap = scenario, h, diagram, on_lap
        self.next_check = 0.0
        self.next_stability = 0.0
        self.unstable_since = None
        self.failure = None
        self.reached_laps = False
        self.counter = LapCounter(scenario.track.start_phase)
        self.laps: list[dict] = []
        self.current = None
        self.pose_error_sum, self.samples = 0.0, 0
        self.checks = FailureChecks(
            scenario.end.max_speed_m_per_s,
            scenario.tension_limit_N or h.models.true_robot.max_tension,
            scenario.end.target_lost_timeout_s,
        )
        self.tau_t = scenario.tca.tau_threshold_N
        self.f_px = scenario.camera.intrinsics.fx
        self.s_star = h.s_desired

    def _context(self, system, root):
        return system.GetMyContextFromRoot(root)

    def __call__(self, root):
        t = root.get_time()
        if t < self.next_check:
            return EventStatus.DidNothing()
        self.next_check = t + self.s.control_period
        h = self.h
        pc = self._context(h.plant, root)
        x = pc.get_continuous_state_vector().CopyToVector()
        tau = h.plant.tension_output.Eval(pc)
        if self.current is None:
            self.current = _LapStatistics(
                0,
                t,
                h.winches.cable_length_output.Eval(self._context(h.winches, root)),
                tau,
            )
        fc = self._context(h.feature_extraction, root)
        visible = h.feature_extraction.visible_output.Eval(fc)[0] > 0.5
        failure = self.checks.check(t, x, tau, visible)
        if failure:
            return self._fail(failure)
        # Statistics of this sample.
        X_WP = h.plant.X_WP_output.Eval(pc)
        X_hat = h.estimator.X_WP_hat_output.Eval(self._context(h.estimator, root))
        e_pos = float(np.linalg.norm(X_hat.translation() - X_WP.translation()))
        e_ang = _rotation_angle((X_hat.rotation().inverse() @ X_WP.rotation()).matrix())
        s = h.feature_extraction.features_output.Eval(fc)
        e = s - self.s_star
        e_px = self.f_px * float(np.hypot(e[3], e[4]))
        corrected = False
        if h.fixed_extraction is not None:
            corrected = (
                h.fixed_extraction.visible_output.Eval(
                    self._context(h.fixed_extraction, root)
                )[0]
                > 0.5
            )
        n_slack = int(np.sum(tau < self.tau_t))
        self.pose_error_sum += e_pos
        self.samples += 1
        self.current.add(
            tau, n_slack, e_pos, e_ang, e_px, float(np.linalg.norm(e)), corrected
        )
        if t >= self.next_stability:
            self.next_stability = t + self.s.stability_check_period_s
            min_eig = h.monitor.stability_output.Eval(self._context(h.monitor, root))[0]
            self.current.add_stability(min_eig)
            if not min_eig > 0.0:
                if self.unstable_since is None:
                    self.unstable_since = t
                if t - self.unstable_since > self.s.stability_lost_timeout_s:
                    return self._fail(
                        f"stability lost: Π > 0 (eq. 10) lost for more than "
                        f"{self.s.stability_lost_timeout_s:g} s (since t = "
                        f"{self.unstable_since:.2f} s, "
                        f"{int(np.sum(tau >= self.tau_t))} cables taut)"
                    )
            else:
                self.unstable_since = None
        # Laps.
        phase = h.track.phase(t)
        if self.counter.update(phase):
            self.laps.append(self.current.summary(t, complete=True))
            lengths = h.winches.cable_length_output.Eval(self._context(h.winches, root))
            self.current = _LapStatistics(self.counter.laps, t, lengths, tau)
            self.on_lap(self.laps)
            if self.s.laps is not None and self.counter.laps >= self.s.laps:
                self.reached_laps = True
                return EventStatus.ReachedTermination(self.diagram, "laps completed")
        return EventStatus.DidNothing()

    def _fail(self, message):
        self.failure = message
        return EventStatus.Failed(self.diagram, message)

    def finish(self, t: float) -> None:
        """Counts a lap completed after the last check (the run's end)."""
        if self.current is not None and self.counter.update(self.h.track.phase(t)):
            self.laps.append(self.current.summary(t, complete=True))
            self.current = None

    def partial_lap(self, t):
        if self.current is None or self.current.n == 0:
            return None
        return self.current.summary(t, complete=False)


def slack_accumulation(laps: list[dict]) -> dict:
    """Per-lap drift of the cable lengths and tensions at the lap starts
    (least-squares slope over complete laps): the slack accumulation."""
    starts = [lap for lap in laps if lap.get("start_cable_length_m")]
    if len(starts) < 3:
        return {}
    k = np.array([lap["lap"] for lap in starts], float)
    L = np.array([lap["start_cable_length_m"] for lap in starts])
    tau = np.array([lap["start_tension_N"] for lap in starts])
    # Skip lap 0 (the start transient, from rest to the tracking lag).
    k, L, tau = k[1:], L[1:], tau[1:]
    A = np.stack([k, np.ones_like(k)], axis=1)
    dl = np.linalg.lstsq(A, L, rcond=None)[0][0]
    dtau = np.linalg.lstsq(A, tau, rcond=None)[0][0]
    return {
        "cable_length_drift_mm_per_lap": (1e3 * dl).tolist(),
        "lap_start_tension_drift_N_per_lap": dtau.tolist(),
        "lap_start_tension_N_first": tau[0].tolist(),
        "lap_start_tension_N_last": tau[-1].tolist(),
    }


def simulate_tracking(scenario: TrackingScenario, out=None, models=None, label=None):
    """Builds and simulates a tracking scenario. With `out`, the signals are
    streamed to out/signals and the laps written to out/laps.json as they
    complete. Returns (metrics dict, TrackingHandles)."""
    scenario = scenario.resolved()
    out = Path(out) if out is not None else None
    signals_dir = out / "signals" if out is not None else None
    diagram, h = make_tracking_diagram(scenario, models=models, signals_dir=signals_dir)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    x0 = settled_state(scenario, h.models.true_robot, h.initial_lengths)
    h.plant.GetMyMutableContextFromRoot(root).SetContinuousState(x0)

    def on_lap(laps):
        if out is not None:
            write_json(out / "laps.json", {"laps": laps})

    ending = _TrackingEnding(scenario, h, diagram, on_lap)
    on_lap([])  # laps.json exists from the start
    simulator.set_monitor(ending)
    status, failure, extra = "ok", None, {}
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        simulator.Initialize()
        advance(simulator, scenario.duration_s, label or "tracking", chunks=1000)
    except KeyboardInterrupt as e:
        status, extra["signal"] = "interrupted", interrupt_signal(e)
        failure = interrupt_reason(extra["signal"])
    except Exception as e:  # a failed run keeps its laps and chunks
        status = "failed"
        failure = ending.failure or " ".join(str(e).split()) or type(e).__name__
        if ending.failure is None:
            extra["error"] = traceback.format_exc()
    wall = time.perf_counter() - start
    # CPU time too: on a shared machine the wall time measures the load.
    cpu = time.process_time() - cpu_start
    t_end = root.get_time()
    with signals_ignored():
        if h.logger is not None:
            h.logger.flush()
        if status == "ok":
            ending.finish(t_end)
        laps = list(ending.laps)
        partial = ending.partial_lap(t_end)
        if partial is not None:
            laps.append(partial)
        if out is not None:
            write_json(out / "laps.json", {"laps": laps})
    completed = ending.counter.laps
    metrics = {
        "status": status,
        "failure_reason": failure,
        "laps_completed": completed,
        "failure_lap": completed + 1 if status == "failed" else None,
        "laps_requested": scenario.laps,
        "tca_enabled": scenario.tca.enabled,
        "fixed_tag": scenario.fixed_tag.enabled,
        "lap_period_s": h.track.lap_period,
        "track_perimeter_m": h.track.perimeter,
        "sim_time_s": t_end,
        "wall_time_s": wall,
        "real_time_factor": t_end / wall if wall > 0 else None,
        "wall_time_per_lap_s": (
            wall * h.track.lap_period / t_end if t_end > 0 else None
        ),
        "extrapolated_wall_time_700_laps_min": (
            700 * wall * h.track.lap_period / t_end / 60 if t_end > 0 else None
        ),
        "pose_error_mean_m": ending.pose_error_sum / max(ending.samples, 1),
        "cpu_time_s": cpu,
        "cpu_time_per_lap_s": cpu * h.track.lap_period / t_end if t_end > 0 else None,
        "chunks_written": h.logger.num_chunks if h.logger is not None else 0,
        **slack_accumulation(ending.laps),
        **extra,
    }
    return metrics, h


def run_tracking(scenario: TrackingScenario, out) -> dict:
    """Simulates a tracking scenario into the run directory `out`:
    meta.json (status, as closed_loop.run), signals/chunk_*.npz, laps.json
    and metrics.json. Returns the metrics."""
    scenario = scenario.resolved()
    scenario.validate()
    models = make_models(scenario)
    run_dir = RunDirectory(out, "tracking", scenario.to_dict(), scenario.seed)
    with sigterm_interrupts():
        try:
            run_dir.meta.update(**models.to_meta(), gravity=GRAVITY_W.tolist())
            run_dir.write_meta()
            metrics, _ = simulate_tracking(scenario, out=run_dir.path, models=models)
        except BaseException as e:
            with signals_ignored():
                interrupted = isinstance(e, KeyboardInterrupt)
                run_dir.finish(
                    "interrupted" if interrupted else "failed",
                    " ".join(str(e).split()) or type(e).__name__,
                    **({} if interrupted else {"error": traceback.format_exc()}),
                )
            raise
    with signals_ignored():
        write_json(run_dir.path / "metrics.json", metrics)
        fields = {k: v for k, v in metrics.items() if k not in ("status",)}
        run_dir.finish(metrics["status"], metrics["failure_reason"], **fields)
    return metrics


__all__ = [
    "FixedTagConfig",
    "KnownTagCorrection",
    "LapCounter",
    "MobileRobot",
    "Track",
    "TrackConfig",
    "TrackingScenario",
    "TwoTagCamera",
    "follow_pose",
    "load_tracking_scenario",
    "make_tracking_diagram",
    "path_tensions",
    "run_tracking",
    "simulate_tracking",
]
