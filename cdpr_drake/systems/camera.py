"""The Camera block of the paper's Fig. 4, in two modes.

- geometric: `GeometricCamera`, an ideal pinhole projection of the tag's four
  corners, with optional pixel noise; no rendering.
- rendered: `add_rendered_camera`, a `RenderedCamera` on the platform that
  renders, with Drake's RenderEngineGl (on a private Xvfb) or RenderEngineVtk
  (headless EGL), a textured AprilTag 36h11 mesh lying on the floor.

Frames: P the platform, C the camera (+Cz along the optical axis, +Cx right,
+Cy down; OpenCV, ViSP and Drake's RgbdSensor agree), T the tag (see
cdpr_drake.model.tag), W the world. The camera sees the tag at
X_CT = (X_WP · X_PC)⁻¹ · X_WT.

Pixels: OpenCV's convention, which Drake's CameraInfo shares: pixel (i, j)
is centred on the integer coordinates (u, v) = (i, j), so the image covers
[−0.5, width − 0.5] × [−0.5, height − 0.5] and the centred principal point
is ((width − 1)/2, (height − 1)/2).

Poses in the config are the paper's [x, y, z (m); a, b, c (deg)] with ViSP's
Rxyz Euler angles, R = Rx(a) Ry(b) Rz(c) (cdpr_drake.model.kinematics).
"""

import os
import select
import shutil
import subprocess
import warnings

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakeRenderEngineGl,
    MakeRenderEngineVtk,
    Mesh,
    PerceptionProperties,
    QueryObject,
    RenderCameraCore,
    RenderEngineGlParams,
    RenderEngineVtkParams,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.primitives import ZeroOrderHold
from pydrake.systems.sensors import CameraInfo, ImageRgba8U

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.camera import CameraConfig, IntrinsicsConfig
from cdpr_drake.model.lens import distort
from cdpr_drake.model.tag import tag_corners_T, tag_mesh_path
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.noise import NoiseBlocks
from cdpr_drake.systems.plant import core_function, packed_pose


class GeometricCamera(DiscreteLeafSystem):
    """An ideal pinhole camera that sees only the tag's four corners.

    Input ports:
      X_WP (abstract RigidTransform): the true platform pose.
    Output ports:
      corners_px (8): [u0, v0, …, u3, v3], the corners in ArUco's order
        (tag_corners_T), in pixels.
      visible (1): 1.0 if the tag faces the camera, is in front of it and all
        four corners are inside the image, else 0.0.

    Rate: a frame is taken at t = k · period (and at initialisation) and held
    until the next one; the outputs come from that state (no direct
    feedthrough). The frame is taken by an unrestricted update, which Drake's
    Simulator applies before the discrete updates of the same time, so a
    FeatureExtraction at the same rate processes the frame of the same tick,
    exactly as with the rendered camera's ZeroOrderHold of the image (an
    abstract, hence unrestricted, update too).

    Equation: X_CT = (X_WP · X_PC)⁻¹ · X_WT, u = fx X/Z + cx, v = fy Y/Z + cy
    for each corner (X, Y, Z) in C, plus N(0, σ²) noise per coordinate drawn
    from a generator seeded by (seed, k), so a run is reproducible (made a
    few frames ahead, systems/noise.py). When the tag is not visible the
    corners of the last visible frame are held. Without a lens and with the
    compiled core built, the frame is its `project_tag` (the same pinhole,
    rounded its own way).

    The camera as built (`lens`, a model.lens.CameraLens; None: the ideal
    pinhole above, operation for operation): its own intrinsics and
    Brown–Conrady distortion (model/lens.py) between the corners'
    normalised coordinates and their pixels, and, with latency_jitter_s > 0,
    each frame k older by δ_k, uniform in [0, latency_jitter_s] from a
    generator seeded by (seed, k, 1): the pose the frame shows is X_WP
    moved back along the platform's twist by δ_k. That needs one more input
    port, V_WP_W (6): the true twist [ω; v] of P in W.
    """

    def __init__(self, config: CameraConfig, lens=None):
        super().__init__()
        config.validate()
        self._X_PC = config.X_PC_transform()
        self._X_WT = config.X_WT_transform()
        self._K = config.K()
        self._width = config.intrinsics.width
        self._height = config.intrinsics.height
        self._tag_size = config.tag_size_m
        self._sigma = config.pixel_noise_std_px
        self._seed = config.seed
        self._period = config.period_s
        self._pixel_noise = NoiseBlocks(self._draw_pixel_noise)
        # Constants of every frame: the corners in T as the 3×4
        # that RigidTransform.multiply takes without a copy (column-major),
        # the intrinsics as floats.
        self._p_TQ = np.asfortranarray(tag_corners_T(self._tag_size).T)
        self._fc = tuple(
            float(v) for v in (*self._K[:2, :2].diagonal(), *self._K[:2, 2])
        )
        self.X_WP_input = self.DeclareAbstractInputPort(
            "X_WP", AbstractValue.Make(RigidTransform())
        )
        self._lens = lens
        # The ideal pinhole's frame in one compiled call (a lens: Python).
        self._core_project = core_function("project_tag") if lens is None else None
        self._X_CP = packed_pose(self._X_PC.inverse())
        self._X_WT_packed = packed_pose(self._X_WT)
        self._p_TQ_rows = np.ascontiguousarray(tag_corners_T(self._tag_size))
        self._camera = np.array([*self._fc, self._width, self._height, 0.0])
        self._frame = np.empty(9)
        self.V_WP_W_input = None
        if lens is not None:
            self._fc = lens.intrinsics(self._K)
            self._distortion = tuple(float(k) for k in lens.distortion)
            if lens.latency_jitter_s > 0.0:
                self.V_WP_W_input = self.DeclareVectorInputPort("V_WP_W", 6)
        # State: [corners (8), visible (1)].
        self._state = self.DeclareDiscreteState(9)
        self.corners_output = self.DeclareVectorOutputPort(
            "corners_px",
            8,
            self._calc_corners,
            {self.discrete_state_ticket(self._state)},
        )
        self.visible_output = self.DeclareVectorOutputPort(
            "visible", 1, self._calc_visible, {self.discrete_state_ticket(self._state)}
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def X_CT(self, X_WP: RigidTransform) -> RigidTransform:
        return (X_WP @ self._X_PC).inverse() @ self._X_WT

    def _frame_pose(self, context) -> RigidTransform:
        """The platform's pose the frame shows: X_WP, or with latency jitter
        X_WP δ_k earlier along its twist."""
        X_WP = self.X_WP_input.Eval(context)
        if self.V_WP_W_input is None:
            return X_WP
        k = int(round(context.get_time() / self._period))
        delay = np.random.default_rng([self._seed, k, 1]).uniform(
            0.0, self._lens.latency_jitter_s
        )
        V = self.V_WP_W_input.Eval(context)
        w, v = np.asarray(V[:3]), np.asarray(V[3:])
        angle = float(np.linalg.norm(w)) * delay
        R = X_WP.rotation()
        if angle > 0.0:
            R = RotationMatrix(AngleAxis(-angle, w / np.linalg.norm(w))) @ R
        return RigidTransform(R, X_WP.translation() - delay * v)

    def _update(self, context, state):
        if self._core_project is not None:
            self._update_compiled(context, state)
            return
        X_CT = self.X_CT(self._frame_pose(context))
        x = state.get_mutable_discrete_state().get_mutable_vector(self._state)
        # tag_in_view and project_tag_corners in one pass, with one projection
        # (not two) and scalar arithmetic on the 4 corners: the same
        # operations as their numpy forms, so the same pixels.
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz) = (
            X_CT.GetAsMatrix34().tolist()
        )
        corners = X_CT.multiply(self._p_TQ).T.tolist()  # p_CQ, 4×3
        # The printed face towards the camera (p_CT · z_T < 0), every corner
        # in front of it and inside the image.
        visible = tx * r02 + ty * r12 + tz * r22 < 0.0
        visible = visible and all(z > 0.0 for _, _, z in corners)
        uv = []
        if visible:
            fx, fy, cx, cy = self._fc
            u_max, v_max = self._width - 0.5, self._height - 0.5
            for X, Y, Z in corners:
                if self._lens is None:
                    u, v = X / Z * fx + cx, Y / Z * fy + cy
                else:
                    x_d, y_d = distort(X / Z, Y / Z, *self._distortion)
                    u, v = x_d * fx + cx, y_d * fy + cy
                if not (-0.5 <= u <= u_max and -0.5 <= v <= v_max):
                    visible = False
                    break
                uv += (u, v)
        if not visible:
            x.SetAtIndex(8, 0.0)
            return
        if self._sigma > 0:
            k = int(round(context.get_time() / self._period))
            uv = (np.array(uv) + self._pixel_noise(k)).tolist()
        x.SetFromVector(np.array([*uv, 1.0]))

    def _update_compiled(self, context, state):
        """_update's frame (no lens) by the compiled core: the same pinhole,
        the same tests, rounded its own way."""
        x = state.get_mutable_discrete_state().get_mutable_vector(self._state)
        frame = self._frame
        M_WP = self._frame_pose(context).GetAsMatrix34().T
        if not self._core_project(
            M_WP, self._X_CP, self._X_WT_packed, self._p_TQ_rows, self._camera, frame
        ):
            x.SetAtIndex(8, 0.0)
            return
        if self._sigma > 0:
            k = int(round(context.get_time() / self._period))
            frame[:8] += self._pixel_noise(k)
        x.SetFromVector(frame)

    def _draw_pixel_noise(self, k: int) -> np.ndarray:
        """Frame k's pixel noise (8), from a generator seeded by (seed, k),
        made a few frames ahead (systems/noise.py)."""
        rng = np.random.default_rng([self._seed, k])
        return rng.normal(0.0, self._sigma, (4, 2)).ravel()

    def _calc_corners(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).value()[:8])

    def _calc_visible(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._state).value()[8])


class PlatformPoseToGeometry(DiscreteLeafSystem):
    """Turns the platform pose into the FramePoseVector that SceneGraph needs
    for the platform frame that carries the camera.

    Input ports: X_WP (abstract RigidTransform).
    Output ports: geometry_pose (abstract FramePoseVector), direct feedthrough.
    """

    def __init__(self, frame_id):
        super().__init__()
        self._frame_id = frame_id
        self.X_WP_input = self.DeclareAbstractInputPort(
            "X_WP", AbstractValue.Make(RigidTransform())
        )
        self.geometry_pose_output = self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: AbstractValue.Make(FramePoseVector()),
            self._calc,
        )

    def _calc(self, context, output):
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, self.X_WP_input.Eval(context))


RENDERER_NAME = "cdpr_camera"


# Both of Drake's engines draw the principal point half a pixel up and left
# of CameraInfo's documented pixel-centre convention (measured here: ArUco
# corners of rendered tags were off by (−0.5, −0.5) px on every pose, with
# RenderEngineVtk and with RenderEngineGl alike); the shift makes the
# rendered images follow OpenCV's convention.
PRINCIPAL_POINT_SHIFT_PX = 0.5


# The background: what the camera sees around the tag (the floor), drawn as
# the clear colour rather than as a floor box: a full-screen floor quad is
# most of RenderEngineGl's per-pixel cost. 0.42 is the grey the lit floor box
# had in VTK's images.
BACKGROUND_GREY = 0.42


# The X display RenderEngineGl uses, decided once per process (Drake opens
# it once and never closes it): None before the first try, "" if there is
# none.
_gl_display: str | None = None


# The renderer kind this process uses ("gl" or "vtk"), once it has one.
_kind_in_use: str | None = None


# The Xvfb this process started, if any (a subprocess.Popen).
_xvfb = None


def _start_xvfb() -> str:
    """Starts a private Xvfb and returns its display (":N"), or "".

    Xvfb picks a free display number (-displayfd) and, with -terminate,
    exits by itself when its last client, this process, goes: it is never
    killed from here, because Drake keeps its X connection until exit. Its
    own session keeps a Ctrl-C at the terminal from killing it before the
    run has saved its outputs."""
    exe = shutil.which("Xvfb")
    if exe is None:
        return ""
    r, w = os.pipe()
    try:
        proc = subprocess.Popen(
            [exe, "-displayfd", str(w), "-screen", "0", "64x64x24"]
            + ["-nolisten", "tcp", "-terminate"],
            pass_fds=(w,),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError:
        os.close(r)
        return ""
    finally:
        os.close(w)
    with os.fdopen(r, "rb") as f:
        ready, _, _ = select.select([f], [], [], 10.0)
        line = f.readline().strip() if ready else b""
    if not line.isdigit():
        proc.kill()
        proc.wait()
        return ""
    global _xvfb
    _xvfb = proc
    return f":{int(line)}"


def _make_gl_engine():
    """RenderEngineGl, on a private Xvfb if Xvfb is installed, else on
    $DISPLAY; None if neither gives a working OpenGL context."""
    global _gl_display
    if _gl_display is None:
        _gl_display = _start_xvfb() or os.environ.get("DISPLAY", "")
    if not _gl_display:
        return None
    params = RenderEngineGlParams()
    params.default_clear_color = Rgba(*(3 * [BACKGROUND_GREY]), 1.0)
    # Drake reads DISPLAY when it opens the display, on the first engine;
    # the environment is restored so that child processes do not see it.
    before = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = _gl_display
    try:
        return MakeRenderEngineGl(params)
    except RuntimeError:
        _gl_display = ""  # Drake's display is opened once: do not retry
        if _xvfb is not None:
            _xvfb.kill()  # no engine will use it (and it may have no client)
        return None
    finally:
        if before is None:
            del os.environ["DISPLAY"]
        else:
            os.environ["DISPLAY"] = before


def make_render_engine(renderer: str = "auto"):
    """(engine, "gl" or "vtk") for camera.renderer: "gl" RenderEngineGl
    (raises ConfigError if it has no display), "vtk" RenderEngineVtk
    (headless, EGL), "auto" GL when it can have a display, else VTK with a
    warning.

    A process keeps the kind of its first engine ("auto" follows it, the
    other kind raises ConfigError): a GLX (GL) and an EGL (VTK) context
    cannot take turns on one thread (seen here: VTK's eglMakeCurrent fails
    after a GL render, and GL's glXMakeCurrent after a VTK one kills the
    process with an X BadAccess error)."""
    global _kind_in_use
    kind = renderer if renderer != "auto" else _kind_in_use
    if _kind_in_use is not None and kind != _kind_in_use:
        raise ConfigError(
            f"camera.renderer: {renderer!r}, but this process already renders "
            f"with {_kind_in_use!r}; GL and VTK cannot share a process"
        )
    if kind != "vtk":
        engine = _make_gl_engine()
        if engine is not None:
            _kind_in_use = "gl"
            return engine, "gl"
        if kind == "gl":
            raise ConfigError(
                "camera.renderer: RenderEngineGl needs an X display; install "
                "Xvfb (apt-get install xvfb) or set camera.renderer=vtk"
            )
        warnings.warn(
            "rendered camera: no Xvfb and no working X display for RenderEngineGl; "
            "using RenderEngineVtk, about ten times slower a frame (apt-get "
            "install xvfb)",
            RuntimeWarning,
            stacklevel=2,
        )
    _kind_in_use = "vtk"
    params = RenderEngineVtkParams()
    params.default_clear_color = 3 * [BACKGROUND_GREY]
    return MakeRenderEngineVtk(params), "vtk"


class RenderedCamera(DiscreteLeafSystem):
    """The colour camera: renders the scene from X_PC on the platform frame
    into an `intrinsics`-sized image, as RgbdSensor's colour port does (no
    depth or label image), and counts its renders (`num_renders`), which
    the tests hold to one a camera frame.

    Input ports: query_object (abstract QueryObject, SceneGraph's).
    Output ports: color_image (abstract ImageRgba8U), computed when
      evaluated and cached until the poses change.
    """

    def __init__(self, frame_id, X_PC, intrinsics: IntrinsicsConfig, renderer_name):
        super().__init__()
        intrinsics.validate("intrinsics")
        self._frame_id = frame_id
        self._X_PC = X_PC
        k = intrinsics
        self._size = (k.width, k.height)
        shift = PRINCIPAL_POINT_SHIFT_PX
        info = CameraInfo(k.width, k.height, k.fx, k.fy, k.cx + shift, k.cy + shift)
        core = RenderCameraCore(
            renderer_name, info, ClippingRange(0.01, 10.0), RigidTransform()
        )
        self._camera = ColorRenderCamera(core, False)
        self.num_renders = 0
        self.query_object_input = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self.color_image_output = self.DeclareAbstractOutputPort(
            "color_image",
            lambda: AbstractValue.Make(ImageRgba8U(*self._size)),
            self._calc,
        )

    def color_image_output_port(self):
        """The colour image port (RgbdSensor's name for it)."""
        return self.color_image_output

    def _calc(self, context, output):
        query = self.query_object_input.Eval(context)
        image = query.RenderColorImage(self._camera, self._frame_id, self._X_PC)
        self.num_renders += 1
        output.get_mutable_value().mutable_data[:] = image.data


def add_rendered_camera(
    builder, X_WP_output_port, config: CameraConfig, scene_graph=None
):
    """Adds the rendered camera to `builder` and returns its colour image
    port (ImageRgba8U, `config.intrinsics` size).

    Adds, each with a name: a SceneGraph ("scene_graph", unless one is given)
    with the renderer of `config.renderer` (make_render_engine); a
    "platform_pose_to_geometry" system that places a "platform" frame at
    X_WP (connected to X_WP_output_port, if given; otherwise its X_WP input
    is left for the caller to connect or export); the tag mesh anchored at
    X_WT, face up, on the renderer's grey background (the floor); a
    RenderedCamera ("camera_sensor") at X_PC on the platform frame; and a
    ZeroOrderHold ("camera_frame_hold") of its image at the camera period.

    The render scene is the tag alone: nothing else is in the camera's view
    (the robot's frame and cables are drawn by the visualizer, not here).

    Rendering happens only at the camera rate: the camera renders on demand
    and only the hold's periodic update pulls its image, so a frame is
    exposed at t = k · period and held. The hold's update is an unrestricted
    one, applied before the discrete updates of the same time, so a
    FeatureExtraction at the same rate processes the frame of the same tick
    (as with GeometricCamera).
    """
    config.validate()
    if scene_graph is None:
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    if not scene_graph.HasRenderer(RENDERER_NAME):
        engine, _ = make_render_engine(config.renderer)
        scene_graph.AddRenderer(RENDERER_NAME, engine)
    source_id = scene_graph.RegisterSource("camera_platform")
    frame_id = scene_graph.RegisterFrame(source_id, GeometryFrame("platform"))

    # The tag: its MTL supplies the texture, so no diffuse colour is set here
    # (Drake warns when both are given).
    tag = GeometryInstance(
        config.X_WT_transform(),
        Mesh(str(tag_mesh_path(config.tag_id, config.tag_size_m)), 1.0),
        "apriltag",
    )
    tag.set_perception_properties(PerceptionProperties())
    scene_graph.RegisterAnchoredGeometry(source_id, tag)

    to_geometry = builder.AddNamedSystem(
        "platform_pose_to_geometry", PlatformPoseToGeometry(frame_id)
    )
    builder.Connect(
        to_geometry.geometry_pose_output, scene_graph.get_source_pose_port(source_id)
    )
    if X_WP_output_port is not None:
        builder.Connect(X_WP_output_port, to_geometry.X_WP_input)

    sensor = builder.AddNamedSystem(
        "camera_sensor",
        RenderedCamera(
            frame_id,
            config.X_PC_transform(),
            config.intrinsics,
            RENDERER_NAME,
        ),
    )
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input)
    k = config.intrinsics
    hold = builder.AddNamedSystem(
        "camera_frame_hold",
        ZeroOrderHold(
            config.period_s, AbstractValue.Make(ImageRgba8U(k.width, k.height))
        ),
    )
    builder.Connect(sensor.color_image_output, hold.get_input_port())
    return hold.get_output_port()
