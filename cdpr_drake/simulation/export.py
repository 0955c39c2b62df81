"""A run directory as ROS 2 messages in an MCAP file, for the tools robot
people already look at robot data with (Foxglove, PlotJuggler, `ros2 bag`).

`export_mcap(run_dir)` reads the run (run_dir.read_run: a finished run's
signals.npz, or a killed run's chunks) and writes one MCAP file with the
ROS 2 profile, every message CDR-encoded with its message definition
embedded, so no ROS install is needed to write or to read it. Written with
`mcap` and `mcap-ros2-support` (the optional `ros` extra). Every message is
stamped with simulation time (header.stamp, and the MCAP log and publish
times, in ns from t = 0), in time order. Topics, where the run has the
signal (m cables named C1…Cm):

  /cdpr/cables                 sensor_msgs/JointState: position = cable_length
                               (m), velocity = cable_velocity (m/s), effort =
                               tension_true (N)
  /cdpr/cables/tension_measured  JointState: effort = tension_measured (N)
  /cdpr/cables/velocity_vs, /cdpr/cables/velocity_tca
                               JointState: velocity = the servo's and TCA's
                               cable velocities (m/s)
  /cdpr/platform/pose          geometry_msgs/PoseStamped: the true X_WP
  /cdpr/platform/twist         geometry_msgs/TwistStamped: v_WP, w_WP (in W)
  /cdpr/platform/pose_estimate PoseStamped: the estimate X_WP_hat
  /tf                          tf2_msgs/TFMessage: world → platform (and →
                               platform_estimate), for 3D views
  /cdpr/features               std_msgs/Float64MultiArray: the six 2.5D
                               features [x, y, log(Z/Z*), θu]
  /cdpr/features_desired       Float64MultiArray, once at the first sample
  /cdpr/stability              std_msgs/Float64: Π's smallest eigenvalue
                               (stability_min_eig), > 0 stable
  /cdpr/camera/image/compressed  sensor_msgs/CompressedImage (JPEG): the
                               frames of the run's camera video (camera.mp4,
                               rendered camera only)
  /cdpr/signals/NAME           Float64MultiArray: every other per-sample
                               signal (n_taut, image_point, target_visible, …)

Frame ids: "world" (W) and "platform" (P). Quaternions are x y z w, as ROS
has them (the run's quat_WP is w x y z).
"""

import dataclasses
from pathlib import Path

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.simulation.run_dir import read_run

WORLD_FRAME = "world"
PLATFORM_FRAME = "platform"
ESTIMATE_FRAME = "platform_estimate"

_HEADER = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"""

_POSE = """
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""

_VECTOR3 = """
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""

_MULTI_ARRAY = """
================================================================================
MSG: std_msgs/MultiArrayLayout
MultiArrayDimension[] dim
uint32 data_offset
================================================================================
MSG: std_msgs/MultiArrayDimension
string label
uint32 size
uint32 stride"""

# The ROS 2 message definitions (with their dependencies, as `ros2 bag`
# stores them), by type name.
MESSAGE_DEFINITIONS = {
    "sensor_msgs/msg/JointState": "std_msgs/Header header\nstring[] name\n"
    "float64[] position\nfloat64[] velocity\nfloat64[] effort" + _HEADER,
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\n"
    "geometry_msgs/Pose pose" + _HEADER + _POSE,
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\n"
    "geometry_msgs/Twist twist"
    + _HEADER
    + """
================================================================================
MSG: geometry_msgs/Twist
Vector3 linear
Vector3 angular"""
    + _VECTOR3,
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms"
    + """
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform"""
    + _HEADER
    + """
================================================================================
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation"""
    + _VECTOR3
    + """
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1""",
    "std_msgs/msg/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data"
    + _MULTI_ARRAY,
    "std_msgs/msg/Float64": "float64 data",
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\n"
    "uint8[] data" + _HEADER,
}

# Signals that have a topic of their own (the others go to /cdpr/signals/).
_TYPED = {
    "t",
    "cable_length",
    "cable_velocity",
    "tension_true",
    "tension_measured",
    "cable_velocity_vs",
    "cable_velocity_tca",
    "p_WP",
    "quat_WP",
    "v_WP",
    "w_WP",
    "state",
    "p_WP_hat",
    "quat_WP_hat",
    "features",
    "features_desired",
    "stability_min_eig",
}

# What the signals of features hold, for the array's label.
FEATURES_LABEL = "x, y, log(Z/Z*), thetau_x, thetau_y, thetau_z"


@dataclasses.dataclass
class Export:
    """What export_mcap wrote: the file, and the messages of each topic."""

    path: Path
    counts: dict


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str) -> dict:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _array(values, label: str) -> dict:
    data = [float(v) for v in np.ravel(values)]
    return {
        "layout": {
            "dim": [{"label": label, "size": len(data), "stride": len(data)}],
            "data_offset": 0,
        },
        "data": data,
    }


def _xyzw(quat_wxyz) -> dict:
    w, x, y, z = (float(q) for q in quat_wxyz)
    return {"x": x, "y": y, "z": z, "w": w}


def _xyz(p) -> dict:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _pose(p, quat) -> dict:
    return {"position": _xyz(p), "orientation": _xyzw(quat)}


def _transform(ns, child, p, quat) -> dict:
    return {
        "header": _header(ns, WORLD_FRAME),
        "child_frame_id": child,
        "transform": {"translation": _xyz(p), "rotation": _xyzw(quat)},
    }


def true_pose_signals(signals: dict):
    """(p_WP, quat_WP w x y z, v_WP, w_WP) per sample, each None where the
    run has none: from those signals, or from a tracking run's plant state
    [quat_WP, p_WP, w_WP, v_WP]."""
    s = signals
    if "p_WP" in s and "quat_WP" in s:
        return s["p_WP"], s["quat_WP"], s.get("v_WP"), s.get("w_WP")
    if "state" in s and np.ndim(s["state"]) == 2 and s["state"].shape[1] == 13:
        x = s["state"]
        return x[:, 4:7], x[:, 0:4], x[:, 10:13], x[:, 7:10]
    return None, None, None, None


def video_frame_times(meta: dict, num_frames: int) -> np.ndarray:
    """The simulated times of the camera video's frames: CameraVideo writes
    one every camera period, latency_s/2 after the exposures, from the
    first exposure on, to the run's end; so its frames are the last
    num_frames of those times."""
    scenario = meta["scenario"]
    period = float(scenario["camera"]["period_s"])
    offset = float(scenario.get("latency_s", 0.0)) / 2.0
    end = float(meta["sim_time_s"])
    last = int(np.floor((end - offset) / period + 1e-9))
    k = np.arange(last - num_frames + 1, last + 1)
    return offset + k * period


def _video_frames(run_dir: Path, meta: dict):
    """[(time s, JPEG bytes)] of the run's camera.mp4 (none without one)."""
    path = run_dir / "camera.mp4"
    if not path.exists():
        return []
    import cv2

    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, bgr = capture.read()
        if not ok:
            break
        ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 90])
        frames.append(jpeg.tobytes())
    capture.release()
    times = video_frame_times(meta, len(frames))
    return list(zip(times, frames, strict=True))


def _numeric(values) -> bool:
    kind = np.asarray(values).dtype
    return np.issubdtype(kind, np.number) or np.issubdtype(kind, np.bool_)


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


def export_mcap(run_dir, out=None) -> Export:
    """Writes run_dir's signals (and camera video) as ROS 2 messages into
    the MCAP file `out` (default run_dir/run.mcap); module docstring for
    the topics. Returns what it wrote. A missing library is a ConfigError
    naming the extra to install."""
    try:
        from mcap_ros2.writer import Writer
    except ImportError as e:
        raise ConfigError(
            f"export --mcap: needs the mcap and mcap-ros2-support packages "
            f"(pip install 'cdpr_drake[ros]'); {e}"
        ) from None
    from cdpr_drake.common.files import atomic_write

    run_dir = Path(run_dir)
    if not (run_dir / "meta.json").exists():
        raise ConfigError(f"RUN_DIR: expected a run directory, got {run_dir}")
    meta, s = read_run(run_dir)
    if "t" not in s or len(s["t"]) == 0:
        raise ConfigError(f"RUN_DIR: {run_dir} holds no samples yet")
    out = Path(out) if out is not None else run_dir / "run.mcap"
    t = np.asarray(s["t"], dtype=float)
    n = len(t)
    per_sample = {
        k: np.asarray(v, dtype=float)
        for k, v in s.items()
        if k not in _TYPED and _numeric(v) and np.ndim(v) >= 1 and len(v) == n
    }
    m = np.shape(s["cable_length"])[1] if "cable_length" in s else 0
    names = [f"C{i + 1}" for i in range(m)]
    p_WP, quat_WP, v_WP, w_WP = true_pose_signals(s)
    frames = _video_frames(run_dir, meta)
    desired = s.get("features_desired")
    if desired is not None and np.ndim(desired) == 2:
        desired = desired[0]  # one row per sample: the first
    counts: dict = {}

    def write(f):
        writer = Writer(f)
        schemas = {
            name: writer.register_msgdef(name, text)
            for name, text in MESSAGE_DEFINITIONS.items()
        }

        def emit(topic, kind, message, ns):
            writer.write_message(topic, schemas[kind], message, ns, ns)
            counts[topic] = counts.get(topic, 0) + 1

        def joints(ns, position=(), velocity=(), effort=()):
            return {
                "header": _header(ns, WORLD_FRAME),
                "name": names,
                "position": [float(v) for v in position],
                "velocity": [float(v) for v in velocity],
                "effort": [float(v) for v in effort],
            }

        frame = 0
        for k in range(n):
            ns = _ns(t[k])
            # Video frames up to this sample's time first: time order.
            while frame < len(frames) and frames[frame][0] <= t[k] + 1e-9:
                fns = _ns(frames[frame][0])
                image = {
                    "header": _header(fns, "camera"),
                    "format": "jpeg",
                    "data": frames[frame][1],
                }
                emit(
                    "/cdpr/camera/image/compressed",
                    "sensor_msgs/msg/CompressedImage",
                    image,
                    fns,
                )
                frame += 1
            if m:
                emit(
                    "/cdpr/cables",
                    "sensor_msgs/msg/JointState",
                    joints(
                        ns,
                        s["cable_length"][k],
                        s["cable_velocity"][k] if "cable_velocity" in s else (),
                        s["tension_true"][k] if "tension_true" in s else (),
                    ),
                    ns,
                )
                if "tension_measured" in s:
                    emit(
                        "/cdpr/cables/tension_measured",
                        "sensor_msgs/msg/JointState",
                        joints(ns, effort=s["tension_measured"][k]),
                        ns,
                    )
                for name in ("cable_velocity_vs", "cable_velocity_tca"):
                    if name in s:
                        topic = "/cdpr/cables/" + name.removeprefix("cable_")
                        emit(
                            topic,
                            "sensor_msgs/msg/JointState",
                            joints(ns, velocity=s[name][k]),
                            ns,
                        )
            transforms = []
            if p_WP is not None:
                pose = {
                    "header": _header(ns, WORLD_FRAME),
                    "pose": _pose(p_WP[k], quat_WP[k]),
                }
                emit("/cdpr/platform/pose", "geometry_msgs/msg/PoseStamped", pose, ns)
                transforms.append(_transform(ns, PLATFORM_FRAME, p_WP[k], quat_WP[k]))
                if v_WP is not None and w_WP is not None:
                    twist = {
                        "header": _header(ns, WORLD_FRAME),
                        "twist": {"linear": _xyz(v_WP[k]), "angular": _xyz(w_WP[k])},
                    }
                    emit(
                        "/cdpr/platform/twist",
                        "geometry_msgs/msg/TwistStamped",
                        twist,
                        ns,
                    )
            if "p_WP_hat" in s and "quat_WP_hat" in s:
                p, q = s["p_WP_hat"][k], s["quat_WP_hat"][k]
                pose = {"header": _header(ns, WORLD_FRAME), "pose": _pose(p, q)}
                emit(
                    "/cdpr/platform/pose_estimate",
                    "geometry_msgs/msg/PoseStamped",
                    pose,
                    ns,
                )
                transforms.append(_transform(ns, ESTIMATE_FRAME, p, q))
            if transforms:
                emit("/tf", "tf2_msgs/msg/TFMessage", {"transforms": transforms}, ns)
            if "features" in s:
                emit(
                    "/cdpr/features",
                    "std_msgs/msg/Float64MultiArray",
                    _array(s["features"][k], FEATURES_LABEL),
                    ns,
                )
            if k == 0 and desired is not None:
                emit(
                    "/cdpr/features_desired",
                    "std_msgs/msg/Float64MultiArray",
                    _array(desired, FEATURES_LABEL),
                    ns,
                )
            if "stability_min_eig" in s:
                value = {"data": float(s["stability_min_eig"][k])}
                emit("/cdpr/stability", "std_msgs/msg/Float64", value, ns)
            for name, values in per_sample.items():
                emit(
                    f"/cdpr/signals/{name}",
                    "std_msgs/msg/Float64MultiArray",
                    _array(values[k], name),
                    ns,
                )
        writer.finish()

    atomic_write(out, write)
    return Export(out, counts)


def read_counts(path) -> dict:
    """{topic: messages} from an MCAP file's summary (no decoding)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.id: c.topic for c in summary.channels.values()}
    return {
        channels[i]: int(n)
        for i, n in summary.statistics.channel_message_counts.items()
    }
