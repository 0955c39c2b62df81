"""What the simulator can run, as bounds with their reasons, and the checks
that apply them; every entry point (run, tracking, plant-demo, sweep
samples, workspace) reaches them through the configs' `validate`.

Impossible or out of reach is refused (ConfigError, the bound in the
message); merely implausible is a warning line (`warn_once`) and the run
goes on. The bounds:

- The cable modes. The platform on its taut cables is a mass-spring-damper
  whose fastest rate |λ| (cable_mode_rate: the linearised cables' stiffness
  EA/l and damping against the platform's mass and inertia) sets the
  explicit integrator's step, about 2/|λ|. At most MAX_MODE_RATE_PER_S: a
  simulated second in about 10^4 steps, seconds of wall time; ACROBOT's
  fastest mode is near 130 rad/s. A stiffer or more damped robot is
  refused rather than switched to an implicit integrator, since the plant
  has no Jacobian and Drake's would difference 12 states at every step. A
  winch's velocity loop is a first-order lag of its own: 0 (ideal) or at
  least 1/MAX_MODE_RATE_PER_S.
- The integrator: max_step_size at least MIN_MAX_STEP_S = 1/MAX_MODE_RATE_PER_S,
  the step that resolves the fastest mode allowed (a smaller one resolves
  nothing more and costs 10^5 steps a simulated second per 10 µs);
  accuracy within ACCURACY_RANGE (below it the error control asks for steps
  near Drake's 1e-14 s floor and stops with "Error control wants to select
  step smaller than minimum allowed").
- Rates of the Python loops, each update a Python call of 10-100 µs:
  control at most MAX_CONTROL_RATE_HZ (real visual servo loops run at the
  camera's rate, 25 Hz in the paper, and high-speed cameras reach 1 kHz),
  the camera at most MAX_CAMERA_RATE_HZ, the logs at most MAX_LOG_RATE_HZ
  (six samples a period of the fastest mode allowed, 1.6 kHz).
- Times: settle_s at most MAX_SETTLE_S (the platform settles in seconds;
  ACROBOT's scenarios settle 3 s), duration_s at most MAX_DURATION_S (the
  tracking experiment's day-long cap is 86400 s).
- The camera: an image at most MAX_IMAGE_PX a side (the renderer's colour
  buffer is w·h·4 bytes, 64 MiB at 4096², drawn in software seconds a
  frame; 100000² does not fit a buffer), a field of view within
  FIELD_OF_VIEW_DEG on both axes (the renderer's perspective projection
  degenerates towards 0° and 180°), tag ids of the AprilTag 36h11 family.
- Names that become folders (`experiment`, a sweep's `name`): no path
  separator, no `..`, so nothing is written outside the folder asked for.
- Implausible, warned: an inertia whose principal moments are more than
  INERTIA_RATIO times off those of a solid box of the platform's mass and
  size (its anchor points' bounding box). Mass within that box gives at
  most 3 times the solid box's moment (all of it at the corners); 10 leaves
  room for mass beyond the anchors (tooling, a camera arm). CASPR's 1 kg·m²
  placeholders are what it catches: 96 times the box on CASPR's ACROBOT
  (1 kg, 0.33 × 0.35 × 0.13 m), which a bound of 100 would pass.
"""

import math
import sys

import numpy as np

from cdpr_drake.common.errors import ConfigError, positive_number

# The cable modes' fastest rate |λ|, 1/s, and the integrator's smallest
# max_step_size, which resolves it.
MAX_MODE_RATE_PER_S = 1e4
MIN_MAX_STEP_S = 1.0 / MAX_MODE_RATE_PER_S
ACCURACY_RANGE = (1e-10, 1.0)

MAX_CONTROL_RATE_HZ = 1000.0
MAX_CAMERA_RATE_HZ = 1000.0
MAX_LOG_RATE_HZ = 1e4

MAX_SETTLE_S = 60.0
MAX_DURATION_S = 1e6

MAX_IMAGE_PX = 4096
FIELD_OF_VIEW_DEG = (1.0, 170.0)

# AprilTag 36h11 has 587 codes (cv2.aruco.DICT_APRILTAG_36h11).
TAG_36H11_IDS = 587

INERTIA_RATIO = 10.0

# kinematics.GRAVITY_W's magnitude (kinematics imports robot, which checks
# the weight against the cables before kinematics exists).
GRAVITY_M_PER_S2 = 9.81


def rate_at_most(value, limit_hz: float, field: str, why: str) -> float:
    """A rate in Hz: positive, at most limit_hz (why: the reason, in words)."""
    rate = positive_number(value, field)
    if rate > limit_hz:
        raise ConfigError(
            f"{field}: expected at most {limit_hz:g} Hz ({why}), got {value!r}"
        )
    return rate


def at_most(value, limit: float, field: str, unit: str, why: str) -> float:
    """A number already checked by the caller, refused above `limit`."""
    if value > limit:
        raise ConfigError(
            f"{field}: expected at most {limit:g} {unit} ({why}), got {value!r}"
        )
    return float(value)


def plain_name(value, field: str) -> str:
    """A name that becomes a folder: a non-empty string without a path
    separator, `..` or NUL, or a ConfigError naming `field`."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{field}: expected a name, got {value!r}")
    if any(c in value for c in "/\\\0") or ".." in value or value in (".", "~"):
        raise ConfigError(
            f"{field}: expected a name, not a path (no '/', '\\' or '..'), "
            f"got {value!r}"
        )
    return value


def tag_id(value, field: str) -> int:
    """An AprilTag 36h11 id, 0 to TAG_36H11_IDS − 1."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{field}: expected a whole number, got {value!r}")
    if not 0 <= value < TAG_36H11_IDS:
        raise ConfigError(
            f"{field}: expected an AprilTag 36h11 id, 0 to {TAG_36H11_IDS - 1}, "
            f"got {value}"
        )
    return int(value)


def image_side(value: int, field: str) -> int:
    """An image's width or height (a whole number ≥ 1, checked before)."""
    if value > MAX_IMAGE_PX:
        raise ConfigError(
            f"{field}: expected at most {MAX_IMAGE_PX} px (the renderer's "
            f"colour buffer; 4096² is 64 MiB a frame), got {value}"
        )
    return value


def focal_length(f: float, size: int, field: str) -> float:
    """A focal length in px (positive, checked before) whose field of view
    over `size` px is within FIELD_OF_VIEW_DEG."""
    fov = math.degrees(2.0 * math.atan(size / (2.0 * f)))
    low, high = FIELD_OF_VIEW_DEG
    if not low <= fov <= high:
        f_lo = size / (2.0 * math.tan(math.radians(high) / 2))
        f_hi = size / (2.0 * math.tan(math.radians(low) / 2))
        raise ConfigError(
            f"{field}: expected {f_lo:.3g} to {f_hi:.3g} px, a field of view of "
            f"{low:g} to {high:g} deg over {size} px (what the renderer "
            f"projects), got {f!r} ({fov:.3g} deg)"
        )
    return f


def simulator_step(max_step_size: float, accuracy: float, where: str) -> None:
    """max_step_size ≥ MIN_MAX_STEP_S and accuracy within ACCURACY_RANGE
    (both positive, checked before)."""
    if max_step_size < MIN_MAX_STEP_S:
        raise ConfigError(
            f"{where}.max_step_size: expected at least {MIN_MAX_STEP_S:g} s, the "
            f"step of the fastest cable mode allowed ({MAX_MODE_RATE_PER_S:g} "
            f"1/s); a smaller one resolves nothing more and costs "
            f"{1 / max_step_size:.3g} steps a simulated second, got {max_step_size!r}"
        )
    low, high = ACCURACY_RANGE
    if not low <= accuracy <= high:
        raise ConfigError(
            f"{where}.accuracy: expected {low:g} to {high:g} (a relative "
            f"accuracy; below {low:g} the error control asks for steps near "
            f"the 1e-14 s floor), got {accuracy!r}"
        )


def winch_time_constant(value: float, field: str) -> float:
    """0 (an ideal winch) or at least 1/MAX_MODE_RATE_PER_S (≥ 0, checked
    before)."""
    low = 1.0 / MAX_MODE_RATE_PER_S
    if 0.0 < value < low:
        raise ConfigError(
            f"{field}: expected 0 (an ideal winch) or at least {low:g} s (a "
            f"lag faster than {MAX_MODE_RATE_PER_S:g} 1/s is beyond the "
            f"integrator's steps), got {value!r}"
        )
    return value


def holds_its_weight(num_cables: int, max_tension: float, mass: float, where):
    """Refuses cables that together cannot pull the platform's weight:
    |Σ τ_i u_i| ≤ m τ_max, so m τ_max ≥ M g is needed wherever it is."""
    weight = mass * GRAVITY_M_PER_S2
    if num_cables * max_tension < weight:
        raise ConfigError(
            f"{where}.max_tension_N: {num_cables} cable(s) of at most "
            f"{max_tension:g} N cannot hold the platform's weight, {weight:.4g} N "
            f"({mass:g} kg); expected at least {weight / num_cables:.4g} N"
        )


def cable_mode_rate(robot, R_WP: np.ndarray, p_WP: np.ndarray, parts="all"):
    """The fastest rate |λ| (1/s) of the platform on its taut cables at the
    pose (R_WP, p_WP), linearised: M q̈ + C q̇ + K q = 0 with q the platform's
    rotation and translation about its centre of mass, K = W diag(EA/l) Wᵀ
    and C = W diag(c) Wᵀ (the cables' wrench matrix W about the centre of
    mass), M = diag(I_W, m). `parts` "stiffness" or "damping" keeps one of
    K and C; "translation" drops the rotation. Cables of zero length there
    pull in no direction and are left out."""
    p_PB_W = robot.p_PB @ R_WP.T
    p_AB = p_WP + p_PB_W - robot.p_WA
    d = np.sqrt((p_AB * p_AB).sum(axis=1))
    keep = d > 1e-9
    u = p_AB[keep] / d[keep, None]
    r = p_PB_W[keep] - R_WP @ robot.p_PScm
    W = np.hstack([np.cross(r, u), u]).T  # 6 × m
    k = robot.EA[keep] / d[keep] * (parts != "damping")
    c = robot.damping[keep] * (parts != "stiffness")
    M = np.zeros((6, 6))
    M[:3, :3] = R_WP @ robot.I_Scm_P @ R_WP.T
    M[3:, 3:] = robot.mass * np.eye(3)
    if parts == "translation":
        W, M = W[3:], M[3:, 3:]
    n = M.shape[0]
    M_inv = np.linalg.inv(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -M_inv @ (W * k) @ W.T
    A[n:, n:] = -M_inv @ (W * c) @ W.T
    return float(np.abs(np.linalg.eigvals(A)).max())


def cable_modes_in_reach(robot, R_WP, p_WP, where: str, pose_name: str) -> None:
    """Refuses a robot whose cable modes at the pose are faster than
    MAX_MODE_RATE_PER_S, naming the field that makes them so: the damping
    or the stiffness (whichever alone is too fast), or the inertia where
    the translation alone would be in reach."""
    rate = cable_mode_rate(robot, R_WP, p_WP)
    if not rate > MAX_MODE_RATE_PER_S:  # NaN: a pose no cable reaches
        return
    damped = cable_mode_rate(robot, R_WP, p_WP, "damping")
    field = "cable_damping_Ns_per_m" if damped > MAX_MODE_RATE_PER_S else "cable_EA_N"
    if cable_mode_rate(robot, R_WP, p_WP, "translation") <= MAX_MODE_RATE_PER_S:
        field = "inertia_P_about_com"
    I_min = float(np.linalg.eigvalsh(robot.I_Scm_P).min())
    raise ConfigError(
        f"{where}.{field}: the platform's fastest cable mode at {pose_name} is "
        f"{rate:.3g} 1/s (EA up to {robot.EA.max():g} N, damping up to "
        f"{robot.damping.max():g} N s/m, mass {robot.mass:g} kg, smallest "
        f"principal inertia {I_min:.3g} kg m²); expected at most "
        f"{MAX_MODE_RATE_PER_S:g} 1/s, what the explicit integrator steps "
        f"through (steps of {MIN_MAX_STEP_S:g} s): softer or less damped "
        f"cables, or a heavier platform"
    )


def inertia_plausibility(robot, where: str) -> str | None:
    """A warning line if a principal moment of the inertia is more than
    INERTIA_RATIO times off that of a solid box of the platform's mass and
    the anchor points' bounding box (platform_size_m where the anchors
    span less than a plane), else None."""
    size = np.ptp(robot.p_PB, axis=0)
    if np.count_nonzero(size > 1e-9) < 2:
        size = np.asarray(robot.platform_size, dtype=float)
    a2 = size * size
    box = robot.mass / 12.0 * np.sort([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])
    moments = np.linalg.eigvalsh(robot.I_Scm_P)
    ratio = np.maximum(moments / box, box / moments)
    if not ratio.max() > INERTIA_RATIO:
        return None
    return (
        f"{where}.inertia_P_about_com: principal moments "
        f"{[float(f'{x:.3g}') for x in moments]} kg m² are up to "
        f"{ratio.max():.3g} times off a solid box of {robot.mass:g} kg and "
        f"{' × '.join(f'{s:.3g}' for s in size)} m "
        f"({[float(f'{x:.3g}') for x in box]}); expected within "
        f"{INERTIA_RATIO:g} times (a placeholder inertia?)"
    )


_warned: set[str] = set()


def warn_once(line: str) -> None:
    """Prints `cdpr-drake: warning: line` to stderr, once per process."""
    if line not in _warned:
        _warned.add(line)
        print(f"cdpr-drake: warning: {line}", file=sys.stderr)
