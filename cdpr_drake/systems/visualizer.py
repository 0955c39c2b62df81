"""Meshcat visualisation of a CDPR: a live view and a recorded HTML replay.

`CdprVisualizer` draws the frame, the exit points with their cable labels
(C1…Cm), the platform, the camera frustum, the tag, the cables in three
styles (taut: coloured by tension; below τ_t: thin and grey; slack, at zero
force: grey and dashed), the estimated pose as a ghost, and a heads-up
display: the time and the tension legend with its numbers. The view is
framed on the robot's frame. `add_visualizer` wires it to any diagram's
ports. `start_recording` / `write_recording` turn a run into a
self-contained `recording.html` (Meshcat's StartRecording /
PublishRecording / StaticHtml).

Why the cables are drawn the way they are: a Meshcat animation records only
transforms and properties, never SetObject (so SetLineSegments with a new
Rgba would not replay). Each cable is therefore a fixed unit object along +z,
placed at A_i by a transform, stretched to |A_i B_i| by the "scale" property,
coloured through its material's "color[r]", "color[g]", "color[b]" and
switched between its three forms by "visible". The time readout is made the
same way: one quad per digit value in each digit's place, shown by
"visible". All of these are recorded, and they behave the same in a live
browser and in the replay. How text is drawn at all: meshcat_text.
"""

import logging
import math
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import EventStatus
from pydrake.systems.sensors import ImageRgba8U

from cdpr_drake.common.files import atomic_write
from cdpr_drake.model.robot import Robot
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.meshcat_text import (
    CAMERA_FOV_DEG,
    HUD_DEPTH,
    HUD_PARENT,
    glyph_image,
    hud_left,
    hud_metres,
    image_quad,
    label_image,
    legend_image,
    readout_panel_image,
    set_quad,
)

# The jet-like colormap of cable tension: evenly spaced stops at 0, ¼, ½, ¾
# and 1 of the maximum tension (blue, cyan, green, yellow, red).
_TENSION_COLORS = ((0, 0, 1), (0, 1, 1), (0, 1, 0), (1, 1, 0), (1, 0, 0))


# Magenta is in no tension colour, so a screenshot can find the platform.
PLATFORM_RGBA = Rgba(0.85, 0.1, 0.85, 1.0)


ESTIMATE_RGBA = Rgba(0.4, 0.6, 1.0, 0.3)


# A cable below τ_t that still pulls: solid, thinner and grey.
BELOW_THRESHOLD_RGBA = Rgba(0.55, 0.55, 0.55, 1.0)


# A slack cable, at zero force: dashed and darker grey.
SLACK_RGBA = Rgba(0.35, 0.35, 0.35, 1.0)


# The three forms of a cable, in the order of CdprVisualizer's children.
TAUT, BELOW_THRESHOLD, SLACK = 0, 1, 2
CABLE_FORMS = ("taut", "below", "slack")


# The time readout: "#" is a digit's place (up to 9999.99 s).
READOUT_TEMPLATE = "t = ####.## s"


# The cable labels' height, in window heights.
LABEL_HEIGHT = 0.035


# A digit's place not drawn yet (None is a blank place).
_UNSENT = -1


FRAME_RGBA = Rgba(0.15, 0.15, 0.15, 1.0)


EXIT_POINT_RGBA = Rgba(0.1, 0.1, 0.1, 1.0)


FRUSTUM_RGBA = Rgba(0.95, 0.5, 0.0, 1.0)


# Recording times are floored to frames; a publish at k/fps can land at
# k − ε in floating point, so nudge it into its own frame.
_FRAME_NUDGE_S = 1e-6


DEFAULT_RECORDING_FPS = 25.0


def tension_color(tau: float, max_tension: float) -> tuple[float, float, float]:
    """The colour [r, g, b] of a cable at tension tau: piecewise linear
    through blue (0), cyan (¼), green (½), yellow (¾) and red (max_tension),
    clipped outside [0, max_tension]."""
    # Plain floats: np.interp's call costs more than this, run for every cable
    # at every frame.
    s = min(max(float(tau) / max_tension, 0.0), 1.0)
    k = min(int(s * 4.0), 3)
    w = s * 4.0 - k
    c0, c1 = _TENSION_COLORS[k], _TENSION_COLORS[k + 1]
    return (
        (1.0 - w) * c0[0] + w * c1[0],
        (1.0 - w) * c0[1] + w * c1[1],
        (1.0 - w) * c0[2] + w * c1[2],
    )


# The heads-up display's layout, in window heights.
HUD_MARGIN = 0.02
TIME_HEIGHT = 0.055
LEGEND_HEIGHT = 0.36


def hud_boxes(max_tension: float, tau_threshold: float) -> dict:
    """Where the heads-up display's parts are, as (left, bottom, right, top)
    in window heights from the window's centre (+x right, +y up): "time"
    (the readout's panel) at the top left, "digits" (a list: the readout's
    digit cells, the "#" of READOUT_TEMPLATE) in it, and "legend" under it.
    Their left edges are HUD_MARGIN inside the narrowest window laid out for
    (meshcat_text.HUD_MIN_ASPECT)."""
    left, top = hud_left() + HUD_MARGIN, 0.5 - HUD_MARGIN
    panel = readout_panel_image(READOUT_TEMPLATE)
    width = TIME_HEIGHT * panel.shape[1] / panel.shape[0]
    time = (left, top - TIME_HEIGHT, left + width, top)
    # The panel has a cell of margin each side.
    cell = width / (len(READOUT_TEMPLATE) + 2)
    digits = [
        (left + (k + 1) * cell, time[1], left + (k + 2) * cell, top)
        for k, c in enumerate(READOUT_TEMPLATE)
        if c == "#"
    ]
    legend = legend_image(max_tension, tau_threshold, tension_color)
    width = LEGEND_HEIGHT * legend.shape[1] / legend.shape[0]
    top = time[1] - 0.015
    return dict(
        time=time,
        digits=digits,
        legend=(left, top - LEGEND_HEIGHT, left + width, top),
    )


def cable_form(tau: float, tau_threshold: float) -> int:
    """How a cable at tension tau is drawn: TAUT at τ ≥ τ_t, BELOW_THRESHOLD
    at 0 < τ < τ_t, SLACK at zero force (or below, or NaN: no reading)."""
    if tau >= tau_threshold:
        return TAUT
    if tau > 0.0:
        return BELOW_THRESHOLD
    return SLACK


def readout_digits(t: float) -> tuple:
    """The digits (0–9, None for a blank) of the time readout's places in
    READOUT_TEMPLATE at time t, s, clipped to [0, 9999.99]."""
    text = f"{min(max(t, 0.0), 9999.99):7.2f}".replace(".", "")
    return tuple(None if c == " " else int(c) for c in text)


def frame_box(p_WA, margin: float):
    """(lo, hi): the drawn frame, the box through the exit points padded by
    margin, from the floor (z = 0) up."""
    p_WA = np.asarray(p_WA, dtype=float)
    lo = p_WA.min(axis=0) - margin
    hi = p_WA.max(axis=0) + margin
    lo[2] = 0.0
    return lo, hi


# The direction the default view looks from, from the frame's centre.
VIEW_DIRECTION = (1.4, -1.15, 0.7)


def frame_view(lo, hi, fov_deg=CAMERA_FOV_DEG, fill: float = 0.9, shift=0.12):
    """(view_from, view_to), W: a view of the box [lo, hi] from
    VIEW_DIRECTION, at the distance where the box's bounding sphere fills
    `fill` of a vertical field of view of fov_deg (Meshcat's camera), so
    that all of the frame is in a window at least as wide as tall; the box
    is moved `shift` window heights to the right, off the legend."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * np.linalg.norm(hi - lo)
    direction = np.array(VIEW_DIRECTION) / np.linalg.norm(VIEW_DIRECTION)
    half_fov = math.radians(fov_deg) / 2.0
    distance = radius / math.sin(fill * half_fov)
    right = np.cross(-direction, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    # Moving the camera and its target left moves the picture right.
    left = -shift * 2.0 * distance * math.tan(half_fov) * right
    return centre + distance * direction + left, centre + left


def label_positions(p_WA, view_from, view_to, aspects, height=None):
    """(positions m × 3 in W, heights m): labels of the exit points, each
    `height` window heights tall (LABEL_HEIGHT) as seen from view_from
    looking at view_to, of width/height aspects[i], in the plane through
    its exit point that faces the view (facing): just above the point,
    moved sideways as little as keeps any two from overlapping in the
    picture."""
    height = LABEL_HEIGHT if height is None else height
    p_WA = np.asarray(p_WA, dtype=float)
    view_from = np.asarray(view_from, dtype=float)
    R = facing(view_from, view_to).matrix()
    # Each point in the picture: its x and y on the view's axes over its
    # depth, in window heights (the view spans tan(fov/2) each side).
    per_depth = 2.0 * math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)
    p_V = (p_WA - view_from) @ R
    depth = -p_V[:, 2]
    xy = p_V[:, :2] / (depth * per_depth)[:, np.newaxis]
    centre = xy + [0.0, 0.9 * height]
    half = 0.5 * height * np.asarray(aspects, dtype=float)
    m = len(p_WA)
    for _ in range(100):
        moved = False
        for i in range(m):
            for j in range(i + 1, m):
                gap_x = half[i] + half[j] - abs(centre[i, 0] - centre[j, 0])
                gap_y = height - abs(centre[i, 1] - centre[j, 1])
                if gap_x > 1e-9 and gap_y > 1e-9:
                    # Apart sideways, the one on the left to the left.
                    side = 1.0 if (xy[i, 0], i) < (xy[j, 0], j) else -1.0
                    centre[i, 0] -= side * 0.5 * gap_x
                    centre[j, 0] += side * 0.5 * gap_x
                    moved = True
        if not moved:
            break
    offset = (centre - xy) * (depth * per_depth)[:, np.newaxis]
    positions = p_WA + offset @ R[:, :2].T
    return positions, height * depth * per_depth


def facing(view_from, view_to) -> RotationMatrix:
    """R_WL of a label that faces the view (its +z towards view_from, its +y
    up)."""
    n = np.asarray(view_from, float) - np.asarray(view_to, float)
    n /= np.linalg.norm(n)
    x = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(x) < 1e-9:  # seen from straight above
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return RotationMatrix(np.column_stack([x, np.cross(n, x), n]))


def _intrinsics(camera_intrinsics):
    """(width, height, fx, fy, cx, cy) of a Drake CameraInfo or of anything
    with those attributes (cdpr_drake.model.camera.IntrinsicsConfig)."""
    k = camera_intrinsics
    if hasattr(k, "focal_x"):
        return (
            k.width(),
            k.height(),
            k.focal_x(),
            k.focal_y(),
            k.center_x(),
            k.center_y(),
        )
    return k.width, k.height, k.fx, k.fy, k.cx, k.cy


def frustum_segments(camera_intrinsics, depth: float):
    """(start, end), 3 × 8 each: the edges of the camera's view pyramid in C
    (+Cz the optical axis), cut at `depth` metres; pixel edges at −0.5 and
    width − 0.5 as in cdpr_drake.model.camera. camera_intrinsics: a CameraInfo or
    an IntrinsicsConfig."""
    w, h, fx, fy, cx, cy = _intrinsics(camera_intrinsics)
    uv = [(-0.5, -0.5), (w - 0.5, -0.5), (w - 0.5, h - 0.5), (-0.5, h - 0.5)]
    p_CQ = np.array([[(u - cx) / fx, (v - cy) / fy, 1.0] for u, v in uv]).T * depth
    start = np.hstack([np.zeros((3, 4)), p_CQ])
    end = np.hstack([p_CQ, np.roll(p_CQ, -1, axis=1)])
    return start, end


def box_edges(lo, hi):
    """(start, end), 3 × 12 each: the edges of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corner = {
        ijk: np.where(np.array(ijk) == 1, hi, lo)
        for ijk in np.ndindex(2, 2, 2)  # (0|1, 0|1, 0|1): lo or hi per axis
    }
    start, end = [], []
    for ijk, p in corner.items():
        for axis in range(3):
            if ijk[axis] == 0:
                other = list(ijk)
                other[axis] = 1
                start.append(p)
                end.append(corner[tuple(other)])
    return np.array(start).T, np.array(end).T


def _dashes(n: int):
    """(start, end), 3 × n each: n dashes along the unit segment 0 → +z."""
    z0 = np.arange(n) / n
    zeros = np.zeros(n)
    return (
        np.vstack([zeros, zeros, z0]),
        np.vstack([zeros, zeros, z0 + 0.5 / n]),
    )


class CdprVisualizer(DiscreteLeafSystem):
    """Draws a CDPR in Meshcat.

    Input ports:
      X_WP (abstract RigidTransform): the platform pose.
      tension (m): cable tensions, N. Each cable is drawn in one of three
        forms (cable_form): taut (τ ≥ tau_threshold), a cylinder coloured by
        `tension_color` from 0 to robot.max_tension; below tau_threshold
        but pulling (0 < τ < τ_t), a thinner grey cylinder; slack (τ = 0,
        or NaN: no reading), a grey dashed line.
      X_WP_hat (abstract RigidTransform), only if show_estimate: the estimated
        pose, drawn as a translucent ghost of the platform.

    No outputs. Rate: a periodic publish every publish_period seconds, plus
    an initialization publish and a forced publish (ForcedPublish), which
    also (re)create the static objects. Every publish passes the context
    time as time_in_recording, so a Meshcat that is recording
    (`start_recording`) keeps each frame of the animation.

    Static objects: the frame (frame_box: the box through the exit points,
    padded by frame_margin, from the floor up), the exit points, the
    platform box (robot.platform_size, centred on P), the camera frustum (if
    X_PC and camera_intrinsics are given; fixed in P, out to frustum_depth)
    and the tag on the floor (if X_WT is given; a black square of side
    tag_size in a white margin, face +Tz). camera_intrinsics is a Drake
    CameraInfo or a cdpr_drake.model.camera.IntrinsicsConfig. Paths are
    under "/" + prefix. With `text`, each exit point is labelled C1…Cm
    (label_positions, facing the view) and a heads-up display under the
    browser camera (paths["hud"]) shows the time (READOUT_TEMPLATE) and the
    tension legend: the colour bar with its numbers, τ_t and the three
    cable forms.

    Sizes follow the frame: cable_radius and exit_point_radius default to
    0.0025 and 0.01 of its largest side; a label is LABEL_HEIGHT of the
    window tall in the first view, above its exit point (label_positions).
    The
    browser's view is set with SetCameraPose(view_from, view_to), in W;
    view_from "frame" (the default) frames the robot's frame (frame_view),
    None leaves the view alone.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        robot: Robot,
        publish_period: float,
        tau_threshold: float = 1.0,
        X_WT: RigidTransform | None = None,
        X_PC: RigidTransform | None = None,
        camera_intrinsics=None,
        show_estimate: bool = False,
        tag_size: float = 0.08,
        frustum_depth: float = 0.2,
        frame_margin: float = 0.045,
        cable_radius: float | None = None,
        exit_point_radius: float | None = None,
        prefix: str = "cdpr",
        view_from="frame",
        view_to=None,
        text: bool = True,
    ):
        super().__init__()
        if not publish_period > 0:
            raise ValueError(f"publish_period: must be > 0, got {publish_period}")
        self._meshcat = meshcat
        self._p_WA = np.array(robot.p_WA, dtype=float)
        self._p_PB = np.array(robot.p_PB, dtype=float)
        self._platform_size = np.array(robot.platform_size, dtype=float)
        self._max_tension = float(robot.max_tension)
        self._tau_threshold = float(tau_threshold)
        self._X_WT = X_WT
        self._X_PC = X_PC
        self._camera_info = camera_intrinsics
        self._tag_size = float(tag_size)
        self._frustum_depth = float(frustum_depth)
        self._frame_margin = float(frame_margin)
        self._box = frame_box(self._p_WA, self._frame_margin)
        size = float(np.max(self._box[1] - self._box[0]))
        self._cable_radius = 0.0025 * size if cable_radius is None else cable_radius
        self._exit_point_radius = (
            0.01 * size if exit_point_radius is None else exit_point_radius
        )
        if isinstance(view_from, str):
            if view_from != "frame":
                raise ValueError(f"view_from: expected 'frame', got {view_from!r}")
            view_from, view_to = frame_view(*self._box)
        self._view = None if view_from is None else (view_from, view_to)
        self._text = bool(text)
        m = robot.num_cables
        root = "/" + prefix
        self.paths = dict(
            root=root,
            frame=f"{root}/frame",
            exit_points=f"{root}/exit_points",
            labels=f"{root}/labels",
            platform=f"{root}/platform",
            platform_box=f"{root}/platform/box",
            camera=f"{root}/platform/camera",
            tag=f"{root}/tag",
            estimate=f"{root}/estimate",
            hud=f"{HUD_PARENT}/{prefix}_hud",
        )
        self.paths["time"] = f"{self.paths['hud']}/time"
        self.paths["legend"] = f"{self.paths['hud']}/legend"
        # One group per cable (transform and scale), with a child per form
        # (colour and visibility).
        self.cable_paths = [f"{root}/cables/C{i + 1}" for i in range(m)]
        self.label_paths = [f"{self.paths['labels']}/C{i + 1}" for i in range(m)]
        self._form_paths = [
            [f"{c}/{form}" for form in CABLE_FORMS] for c in self.cable_paths
        ]
        self._taut_objects = [f"{c}/taut/<object>" for c in self.cable_paths]
        # The digits' quads: [place][digit].
        self.digit_paths = [
            [f"{self.paths['time']}/d{k}/{v}" for v in range(10)]
            for k in range(READOUT_TEMPLATE.count("#"))
        ]
        # The forms and digits last sent. "visible" keys are discrete in the
        # animation, so they are sent only on a change (reset by draw_static).
        self._form = [None] * m
        self._digits = [_UNSENT] * len(self.digit_paths)

        self.X_WP_input = self.DeclareAbstractInputPort(
            "X_WP", AbstractValue.Make(RigidTransform())
        )
        self.tension_input = self.DeclareVectorInputPort("tension", m)
        self.X_WP_hat_input = None
        if show_estimate:
            self.X_WP_hat_input = self.DeclareAbstractInputPort(
                "X_WP_hat", AbstractValue.Make(RigidTransform())
            )
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._on_periodic)
        self.DeclareInitializationPublishEvent(self._on_initialize)
        self.DeclareForcedPublishEvent(self._on_initialize)

    # --- events -------------------------------------------------------------

    def _on_initialize(self, context):
        self.draw_static()
        self._draw(context)
        return EventStatus.Succeeded()

    def _on_periodic(self, context):
        self._draw(context)
        return EventStatus.Succeeded()

    # --- drawing ------------------------------------------------------------

    def draw_static(self) -> None:
        """(Re)creates every object; the moving ones at the identity."""
        mc, p = self._meshcat, self.paths
        mc.Delete(p["root"])
        mc.Delete(p["hud"])
        self._form = [None] * len(self._form)
        self._digits = [_UNSENT] * len(self._digits)
        start, end = box_edges(*self._box)
        mc.SetLineSegments(p["frame"], start, end, 2.0, FRAME_RGBA)
        for i, p_WAi in enumerate(self._p_WA):
            path = f"{p['exit_points']}/A{i + 1}"
            mc.SetObject(path, Sphere(self._exit_point_radius), EXIT_POINT_RGBA)
            mc.SetTransform(path, RigidTransform(p_WAi))
        mc.SetObject(p["platform_box"], Box(*self._platform_size), PLATFORM_RGBA)
        if self._X_PC is not None and self._camera_info is not None:
            mc.SetTransform(p["camera"], self._X_PC)
            start, end = frustum_segments(self._camera_info, self._frustum_depth)
            mc.SetLineSegments(f"{p['camera']}/frustum", start, end, 2.0, FRUSTUM_RGBA)
            mc.SetObject(f"{p['camera']}/body", Box(0.02, 0.02, 0.02), FRUSTUM_RGBA)
        if self._X_WT is not None:
            s = self._tag_size
            # Raised a little above z = 0 so that it does not fight the grid.
            mc.SetObject(
                f"{p['tag']}/margin", Box(1.25 * s, 1.25 * s, 1e-3), Rgba(1, 1, 1, 1)
            )
            mc.SetTransform(f"{p['tag']}/margin", RigidTransform([0, 0, 1e-3]))
            mc.SetObject(f"{p['tag']}/black", Box(s, s, 1e-3), Rgba(0, 0, 0, 1))
            mc.SetTransform(f"{p['tag']}/black", RigidTransform([0, 0, 2e-3]))
            mc.SetTransform(p["tag"], self._X_WT)
        if self.X_WP_hat_input is not None:
            mc.SetObject(
                f"{p['estimate']}/box", Box(*self._platform_size), ESTIMATE_RGBA
            )
        dash_start, dash_end = _dashes(24)
        for path in self.cable_paths:
            # Unit cylinders from z = 0 to z = 1 of the cable's frame.
            mc.SetObject(
                f"{path}/taut", Cylinder(self._cable_radius, 1.0), Rgba(0, 0, 1, 1)
            )
            mc.SetTransform(f"{path}/taut", RigidTransform([0.0, 0.0, 0.5]))
            mc.SetObject(
                f"{path}/below",
                Cylinder(0.6 * self._cable_radius, 1.0),
                BELOW_THRESHOLD_RGBA,
            )
            mc.SetTransform(f"{path}/below", RigidTransform([0.0, 0.0, 0.5]))
            mc.SetLineSegments(f"{path}/slack", dash_start, dash_end, 1.0, SLACK_RGBA)
        if self._view is not None:
            mc.SetCameraPose(np.array(self._view[0]), np.array(self._view[1]))
        if self._text:
            self._draw_labels()
            self._draw_hud()

    def _draw_labels(self) -> None:
        mc = self._meshcat
        view = self._view or frame_view(*self._box)
        R_WL = facing(*view)
        images = [label_image(f"C{i + 1}") for i in range(len(self.label_paths))]
        aspects = [image.shape[1] / image.shape[0] for image in images]
        where, heights = label_positions(self._p_WA, *view, aspects)
        for i, path in enumerate(self.label_paths):
            mesh, _ = image_quad(images[i], heights[i] * aspects[i], f"C{i + 1}.gltf")
            set_quad(mc, path, mesh)
            mc.SetTransform(path, RigidTransform(R_WL, where[i]))

    def _draw_hud(self) -> None:
        """The time readout and the legend, where hud_boxes puts them."""
        mc, p, u = self._meshcat, self.paths, hud_metres
        boxes = hud_boxes(self._max_tension, self._tau_threshold)

        def place(path, mesh, box, z=0.0):
            set_quad(mc, path, mesh)
            x, y = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
            mc.SetTransform(path, RigidTransform([u(x), u(y), z]))

        mc.SetTransform(p["hud"], RigidTransform([0.0, 0.0, -HUD_DEPTH]))
        box = boxes["time"]
        panel = readout_panel_image(READOUT_TEMPLATE)
        place(
            f"{p['time']}/panel",
            image_quad(panel, u(box[2] - box[0]), "time.gltf")[0],
            box,
        )
        for v in range(10):
            glyph = glyph_image(str(v))
            cell = boxes["digits"][0]
            mesh, _ = image_quad(glyph, u(cell[2] - cell[0]), f"digit{v}.gltf")
            for k, cell in enumerate(boxes["digits"]):
                # A little nearer the camera than the panel.
                place(self.digit_paths[k][v], mesh, cell, 1e-4)
                mc.SetProperty(self.digit_paths[k][v], "visible", False)
        box = boxes["legend"]
        legend = legend_image(self._max_tension, self._tau_threshold, tension_color)
        place(
            p["legend"], image_quad(legend, u(box[2] - box[0]), "legend.gltf")[0], box
        )

    def _draw(self, context) -> None:
        mc = self._meshcat
        t = context.get_time() + _FRAME_NUDGE_S
        X_WP = self.X_WP_input.Eval(context)
        tau = self.tension_input.Eval(context)
        mc.SetTransform(self.paths["platform"], X_WP, t)
        if self.X_WP_hat_input is not None:
            X_WP_hat = self.X_WP_hat_input.Eval(context)
            mc.SetTransform(self.paths["estimate"], X_WP_hat, t)
        p_WB = X_WP.multiply(self._p_PB.T).T
        p_AB_W = p_WB - self._p_WA
        d = np.maximum(np.linalg.norm(p_AB_W, axis=1), 1e-9)
        u = p_AB_W / d[:, np.newaxis]
        for i, path in enumerate(self.cable_paths):
            # The cable's frame: origin A_i, +z along u_i, stretched to d_i.
            R_WC = RotationMatrix.MakeFromOneVector(u[i], 2)
            mc.SetTransform(path, RigidTransform(R_WC, self._p_WA[i]), t)
            mc.SetProperty(path, "scale", [1.0, 1.0, d[i]], t)
            tau_i = float(tau[i])
            form = cable_form(tau_i, self._tau_threshold)
            if form != self._form[i]:
                for k, form_path in enumerate(self._form_paths[i]):
                    if self._form[i] is None or k in (form, self._form[i]):
                        mc.SetProperty(form_path, "visible", k == form, t)
                self._form[i] = form
            if form == TAUT:
                r, g, b = tension_color(tau_i, self._max_tension)
                obj = self._taut_objects[i]
                mc.SetProperty(obj, "material.color[r]", r, t)
                mc.SetProperty(obj, "material.color[g]", g, t)
                mc.SetProperty(obj, "material.color[b]", b, t)
        if self._text:
            self._draw_time(context.get_time(), t)

    def _draw_time(self, time: float, t: float) -> None:
        mc = self._meshcat
        for k, digit in enumerate(readout_digits(time)):
            last = self._digits[k]
            if digit == last:
                continue
            paths = self.digit_paths[k]
            if last is _UNSENT:
                # The first frame since draw_static: every quad gets a key,
                # so that none shows before its first change.
                for v, path in enumerate(paths):
                    mc.SetProperty(path, "visible", v == digit, t)
            else:
                # A blank place (None) has no quad to hide or show.
                if last is not None:
                    mc.SetProperty(paths[last], "visible", False, t)
                if digit is not None:
                    mc.SetProperty(paths[digit], "visible", True, t)
            self._digits[k] = digit


def add_visualizer(
    builder,
    meshcat: Meshcat,
    robot: Robot,
    X_WP_port,
    tension_port,
    X_WP_hat_port=None,
    publish_period: float = 1.0 / DEFAULT_RECORDING_FPS,
    name: str = "CdprVisualizer",
    **kwargs,
) -> CdprVisualizer:
    """Adds a CdprVisualizer to `builder`, connected to the given output
    ports (an estimate port turns the ghost on). `kwargs` go to the
    constructor. Returns the system."""
    visualizer = builder.AddNamedSystem(
        name,
        CdprVisualizer(
            meshcat,
            robot,
            publish_period,
            show_estimate=X_WP_hat_port is not None,
            **kwargs,
        ),
    )
    builder.Connect(X_WP_port, visualizer.X_WP_input)
    builder.Connect(tension_port, visualizer.tension_input)
    if X_WP_hat_port is not None:
        builder.Connect(X_WP_hat_port, visualizer.X_WP_hat_input)
    return visualizer


def make_meshcat() -> Meshcat:
    """A Meshcat server on localhost only, on a free port (Drake tries
    7000–7099), started without Drake's "Meshcat listening for connections"
    log line: a run that only records has nobody to tell, and the command
    line prints the address itself when a live view is asked for."""
    logger = logging.getLogger("drake")
    level = logger.level
    # pydrake passes the Python logger's level on to Drake's C++ logger.
    logger.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost"))
    finally:
        logger.setLevel(level)


def start_recording(
    meshcat: Meshcat, frames_per_second: float = DEFAULT_RECORDING_FPS, live=False
) -> None:
    """Starts recording. live=False keeps the recorded frames out of any
    connected browser, which makes each recorded call about 3× cheaper.
    Frames of an earlier recording in this Meshcat are dropped."""
    meshcat.DeleteRecording()
    meshcat.StartRecording(
        frames_per_second=frames_per_second, set_visualizations_while_recording=live
    )


def write_recording(meshcat: Meshcat, path) -> Path:
    """Stops the recording, publishes it (browsers get the animation
    controls) and writes Meshcat's self-contained replay page to `path`,
    atomically. Returns the path."""
    path = Path(path)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    atomic_write(path, lambda f: f.write(html.encode("utf-8")))
    return path


class CameraVideo(DiscreteLeafSystem):
    """Saves what the onboard camera saw, annotated: an MP4 video and a
    contact sheet (PNG) of frames spread over the run.

    Drawn on each frame: the desired tag corners (green, from X_CdT), the
    detected ones (red, reprojected from the detected pose X_CT, corner 0
    marked), the path of the detected tag centre so far (yellow) and its
    desired position (green cross), and the time.

    Input ports:
      rgb_image (abstract ImageRgba8U): the camera image (rendered mode).
      X_CT (abstract RigidTransform): the tag pose found in that image
        (FeatureExtraction's X_CT).
      visible (1): 1.0 if the tag was found (FeatureExtraction's visible).

    Rate: a periodic publish every `period` seconds, `offset` seconds after
    the exposures, at FeatureExtraction's own update (its offset), which
    adds no step to the integrator. A publish sees the state from before
    the updates of its own instant. With offset 0 the frame and the
    detection it reads are both the previous exposure's, and it is drawn at
    once. With offset > 0 the frame is the exposure just taken but the
    detection is still the previous frame's, so each frame is kept until
    the next publish and drawn then with its own detection (one period
    late; `finish` draws the last one without a detection). The video is
    written as it goes; `finish()` closes it and writes the contact sheet.
    A sink like a logger: its frames live in this object, not in the
    context, so use one CameraVideo per simulation.
    """

    def __init__(
        self,
        K: np.ndarray,
        width: int,
        height: int,
        tag_size: float,
        X_CdT: RigidTransform,
        period: float,
        video_path=None,
        sheet_path=None,
        offset: float = 0.0,
        sheet_frames: int = 12,
        sheet_columns: int = 4,
        sheet_scale: float = 0.5,
    ):
        super().__init__()
        import cv2  # only the camera video needs OpenCV here

        from cdpr_drake.model.camera import project_tag_corners

        self._cv2 = cv2
        self._project = project_tag_corners
        self._K = np.asarray(K, dtype=float)
        self._size = (int(width), int(height))
        self._tag_size = float(tag_size)
        self._fps = 1.0 / period
        self._video_path = None if video_path is None else Path(video_path)
        self._sheet_path = None if sheet_path is None else Path(sheet_path)
        self._sheet_frames = int(sheet_frames)
        self._sheet_columns = int(sheet_columns)
        self._sheet_scale = float(sheet_scale)
        uv, _ = project_tag_corners(X_CdT, self._K, self._tag_size)
        self._uv_desired = uv
        self._o_desired = self._pixel(X_CdT.translation())
        self._centre_path = []  # the detected tag centre, px
        # With offset > 0, the frame whose detection comes at the next
        # publish: (time, RGBA image).
        self._delay = offset > 0.0
        self._pending = None
        self._writer = None
        self._thumbs = []  # (time, image), decimated to ≤ 2 sheet_frames
        self._stride = 1
        self._count = 0
        self.num_frames = 0

        self.rgb_image_input = self.DeclareAbstractInputPort(
            "rgb_image", AbstractValue.Make(ImageRgba8U(*self._size))
        )
        self.X_CT_input = self.DeclareAbstractInputPort(
            "X_CT", AbstractValue.Make(RigidTransform())
        )
        self.visible_input = self.DeclareVectorInputPort("visible", 1)
        self.DeclarePeriodicPublishEvent(period, offset, self._on_frame)
        self.DeclareForcedPublishEvent(self._on_frame)

    @staticmethod
    def from_camera_config(config, **kwargs) -> "CameraVideo":
        """From a cdpr_drake.model.camera.CameraConfig (intrinsics, tag, X_CdT,
        period)."""
        k = config.intrinsics
        return CameraVideo(
            config.K(),
            k.width,
            k.height,
            config.tag_size_m,
            config.X_CdT_transform(),
            config.period_s,
            **kwargs,
        )

    def _pixel(self, p_C):
        K = self._K
        return (
            K[0, 0] * p_C[0] / p_C[2] + K[0, 2],
            K[1, 1] * p_C[1] / p_C[2] + K[1, 2],
        )

    def annotate(self, rgba: np.ndarray, X_CT, visible, t: float) -> np.ndarray:
        """The annotated frame (BGR, uint8) of one RGBA image; a visible tag
        also extends the centre path. `visible` None: the frame's detection
        is not known (the run ended first)."""
        cv2 = self._cv2
        bgr = cv2.cvtColor(np.ascontiguousarray(rgba), cv2.COLOR_RGBA2BGR)
        green, red, yellow = (0, 200, 0), (0, 0, 255), (0, 220, 255)
        # Subpixel drawing: coordinates in 1/16 px (shift = 4).
        S = 16.0

        def pts(uv):
            return np.round(np.asarray(uv) * S).astype(np.int32).reshape(-1, 1, 2)

        cv2.polylines(bgr, [pts(self._uv_desired)], True, green, 1, cv2.LINE_AA, 4)
        u, v = self._o_desired
        cv2.drawMarker(bgr, (int(round(u)), int(round(v))), green, cv2.MARKER_CROSS, 12)
        if visible:
            uv, _ = self._project(X_CT, self._K, self._tag_size)
            cv2.polylines(bgr, [pts(uv)], True, red, 2, cv2.LINE_AA, 4)
            c0 = tuple(int(x) for x in np.round(uv[0] * S))
            cv2.circle(bgr, c0, int(4 * S), red, 2, cv2.LINE_AA, 4)
            self._centre_path.append(self._pixel(X_CT.translation()))
        if len(self._centre_path) > 1:
            cv2.polylines(
                bgr, [pts(self._centre_path)], False, yellow, 1, cv2.LINE_AA, 4
            )
        note = {None: "  (no detection: the run ended)", False: "  (tag not found)"}
        label = f"t = {t:5.2f} s" + note.get(visible, "")
        cv2.putText(bgr, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, yellow, 1)
        return bgr

    def _on_frame(self, context):
        visible = self.visible_input.Eval(context)[0] > 0.5
        X_CT = self.X_CT_input.Eval(context)
        pending, self._pending = self._pending, None
        if pending is not None:
            # The frame of the last publish, with the detection made from it.
            self._write(*pending, X_CT, visible)
        image = self.rgb_image_input.Eval(context)
        if not image.data[::16, ::16, 3].any():
            # Never rendered (a hold's initial all-zero image): Initialize
            # publishes at t = 0 before the first exposure is taken.
            return EventStatus.DidNothing()
        if self._delay:
            self._pending = (context.get_time(), np.array(image.data))
        else:
            self._write(context.get_time(), image.data, X_CT, visible)
        return EventStatus.Succeeded()

    def _write(self, t: float, rgba: np.ndarray, X_CT, visible, sheet=True) -> None:
        """Annotates one frame with its detection and adds it to the video
        and (`sheet`) the contact sheet's candidates."""
        bgr = self.annotate(rgba, X_CT, visible, t)
        if self._video_path is not None:
            if self._writer is None:
                fourcc = self._cv2.VideoWriter_fourcc(*"mp4v")
                self._writer = self._cv2.VideoWriter(
                    str(self._video_path), fourcc, self._fps, self._size
                )
            self._writer.write(bgr)
        self.num_frames += 1
        if not sheet:
            return
        # Keep every stride-th frame; halve the kept ones when there are too
        # many, so a long run never holds more than 2 sheet_frames images.
        if self._count % self._stride == 0:
            small = self._cv2.resize(
                bgr, None, fx=self._sheet_scale, fy=self._sheet_scale
            )
            self._thumbs.append((t, small))
            if len(self._thumbs) > 2 * self._sheet_frames:
                self._thumbs = self._thumbs[::2]
                self._stride *= 2
        self._count += 1

    def finish(self) -> dict:
        """Closes the video and writes the contact sheet. Returns the paths
        written, by kind ("video", "contact_sheet")."""
        written = {}
        if self._pending is not None:
            # Its detection came with no publish after it: in the video
            # only, not on the sheet.
            self._write(*self._pending, None, None, sheet=False)
            self._pending = None
        if self._writer is not None:
            self._writer.release()
            self._writer = None
            written["video"] = self._video_path
        if self._sheet_path is not None and self._thumbs:
            pick = np.linspace(0, len(self._thumbs) - 1, self._sheet_frames)
            chosen = [self._thumbs[i][1] for i in sorted(set(pick.round().astype(int)))]
            h, w = chosen[0].shape[:2]
            cols = min(self._sheet_columns, len(chosen))
            rows = -(-len(chosen) // cols)
            sheet = np.full((rows * h, cols * w, 3), 255, np.uint8)
            for n, img in enumerate(chosen):
                r, c = divmod(n, cols)
                sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = img
            self._cv2.imwrite(str(self._sheet_path), sheet)
            written["contact_sheet"] = self._sheet_path
        return written


def add_camera_video(
    builder,
    camera_config,
    rgb_image_port,
    X_CT_port,
    visible_port,
    out_dir,
    offset: float = 0.0,
    name: str = "CameraVideo",
) -> CameraVideo:
    """Adds a CameraVideo writing out_dir/camera.mp4 and
    out_dir/camera_contact_sheet.png, connected to the rendered camera's
    image port and FeatureExtraction's X_CT and visible ports. Call its
    finish() after the simulation."""
    out_dir = Path(out_dir)
    video = builder.AddNamedSystem(
        name,
        CameraVideo.from_camera_config(
            camera_config,
            video_path=out_dir / "camera.mp4",
            sheet_path=out_dir / "camera_contact_sheet.png",
            offset=offset,
        ),
    )
    builder.Connect(rgb_image_port, video.rgb_image_input)
    builder.Connect(X_CT_port, video.X_CT_input)
    builder.Connect(visible_port, video.visible_input)
    return video
