"""Text in a Meshcat scene, for CdprVisualizer: cable labels, the tension
legend and the time readout.

Meshcat, as pydrake drives it, has no text primitive, and a recording keeps
only transforms and properties, so text is drawn as images on flat quads:
each image (drawn by matplotlib's Agg canvas directly, with no pyplot, so no
backend is chosen) becomes an in-memory glTF quad with the unlit material
(KHR_materials_unlit), so that the page shows the image's colours exactly,
whatever the lights, and opts out of the tone mapping (set_quad).
Meshcat's StaticHtml embeds the images, so a recording.html keeps them.

Quads placed under the browser camera's own node (`HUD_PARENT`) move with
the view: a heads-up display that stays in the window's corner as one
orbits. Its layout is in units of the window's height (`hud_metres`), from
Meshcat's default camera, a 75° vertical field of view that Drake's
SetCameraPose keeps.
"""

import base64
import functools
import json
import math

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import InMemoryMesh, Mesh

# The browser camera's node: children of it are drawn in camera coordinates
# (+x right, +y up, looking along −z).
HUD_PARENT = "/Cameras/default/rotated/<object>"

# Meshcat's default camera (three.js PerspectiveCamera(75, …)).
CAMERA_FOV_DEG = 75.0

# The plane of the heads-up display, in front of the camera: beyond its
# near plane (0.01 m) and nearer than anything the robot puts in view.
HUD_DEPTH = 0.1

# The narrowest window the heads-up display is laid out for (width/height);
# a wider one shows it a little inside its left edge.
HUD_MIN_ASPECT = 4.0 / 3.0

# Textures are drawn at this many pixels per unit of window height: sharp
# in a window up to about this tall.
HUD_PX_PER_HEIGHT = 1200.0

MONOSPACE = "DejaVu Sans Mono"  # ships with matplotlib


def hud_metres(u: float) -> float:
    """Metres in the HUD plane of `u` window heights."""
    return u * 2.0 * HUD_DEPTH * math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)


def hud_left() -> float:
    """The window's left edge, in window heights from its centre, for the
    narrowest window laid out for."""
    return -0.5 * HUD_MIN_ASPECT


# --- images -------------------------------------------------------------------


def _figure(width_px: int, height_px: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_px / 100.0, height_px / 100.0), dpi=100)
    figure.patch.set_alpha(0.0)
    FigureCanvasAgg(figure)
    return figure


def _pixels(figure) -> np.ndarray:
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba()).copy()


def _panel(figure, background, radius=0.12) -> None:
    """A rounded rectangle filling the figure (radius: of its height)."""
    from matplotlib.patches import FancyBboxPatch

    w, h = figure.get_size_inches()
    r = radius * h
    figure.patches.append(
        FancyBboxPatch(
            (r, r),
            w - 2 * r,
            h - 2 * r,
            boxstyle=f"round,pad={r}",
            transform=figure.dpi_scale_trans,
            facecolor=background,
            edgecolor="none",
            zorder=-10,  # under the axes and texts
        )
    )


def _points(px: float) -> float:
    return px * 72.0 / 100.0  # figures at 100 dpi


@functools.cache
def label_image(text: str, height_px: int = 64) -> np.ndarray:
    """H × W × 4 RGBA (uint8): `text` in black on a white rounded panel."""
    size = 0.62 * height_px
    width_px = int(math.ceil(0.62 * size * len(text) + 0.7 * height_px))
    figure = _figure(width_px, height_px)
    _panel(figure, (1.0, 1.0, 1.0, 0.92), radius=0.2)
    figure.text(
        0.5,
        0.5,
        text,
        ha="center",
        va="center",
        fontsize=_points(size),
        family=MONOSPACE,
        weight="bold",
        color="black",
    )
    return _pixels(figure)


def _cell(figure, x0_px, cell_px, height_px, char) -> None:
    w, h = figure.get_size_inches() * 100.0
    figure.text(
        (x0_px + 0.5 * cell_px) / w,
        0.27 * height_px / h,
        char,
        ha="center",
        va="baseline",
        fontsize=_points(0.7 * height_px),
        family=MONOSPACE,
        color="black",
    )


def cell_width(height_px: int) -> int:
    """The width of one monospace character cell of the time readout."""
    return int(round(0.7 * 0.602 * height_px))  # DejaVu Sans Mono: 0.602 em


@functools.cache
def glyph_image(char: str, height_px: int = 72) -> np.ndarray:
    """One character cell (transparent background) of the time readout."""
    cell = cell_width(height_px)
    figure = _figure(cell, height_px)
    _cell(figure, 0, cell, height_px, char)
    return _pixels(figure)


@functools.cache
def readout_panel_image(template: str, height_px: int = 72) -> np.ndarray:
    """The time readout's panel: `template`'s characters in cells on a
    white rounded panel, one cell of margin each side; "#" marks a digit's
    cell, left empty for the digit quads."""
    cell = cell_width(height_px)
    figure = _figure(cell * (len(template) + 2), height_px)
    _panel(figure, (1.0, 1.0, 1.0, 0.92))
    for k, char in enumerate(template):
        if char != "#":
            _cell(figure, (k + 1) * cell, cell, height_px, char)
    return _pixels(figure)


def _fmt(value: float) -> str:
    return f"{value:.4g}"


@functools.cache
def legend_image(max_tension: float, tau_threshold: float, color_of) -> np.ndarray:
    """The tension legend (RGBA): the colour bar from 0 to max_tension with
    its numbers (color_of(tau, max_tension) gives a cable's [r, g, b]), τ_t
    marked on it, and the three cable styles: taut, below τ_t, slack."""
    scale = HUD_PX_PER_HEIGHT / 600.0
    w, h = int(200 * scale), int(250 * scale)
    figure = _figure(w, h)
    _panel(figure, (1.0, 1.0, 1.0, 0.92), radius=0.04)
    text = dict(fontsize=_points(13 * scale), color="black")
    figure.text(0.07, 0.9, "cable tension (N)", **text)
    bar = figure.add_axes((0.2, 0.38, 0.12, 0.48))
    tau = np.linspace(0.0, max_tension, 256)
    rgb = np.array([color_of(t, max_tension) for t in tau])[::-1, np.newaxis]
    bar.imshow(
        rgb,
        aspect="auto",
        interpolation="nearest",
        extent=(0.0, 1.0, 0.0, max_tension),
    )
    bar.set_xticks([])
    bar.yaxis.tick_right()
    ticks = np.linspace(0.0, max_tension, 5)
    bar.set_yticks(ticks, [_fmt(t) for t in ticks], **text)
    if 0.0 < tau_threshold < max_tension:
        bar.axhline(tau_threshold, color="black", linewidth=1.5 * scale)
        bar.text(
            -0.25,
            tau_threshold,
            r"$\tau_t$",
            ha="right",
            va="center",
            fontsize=_points(11 * scale),
        )
    for spine in bar.spines.values():
        spine.set_linewidth(0.8 * scale)
    rows = [
        (
            r"taut, $\geq \tau_t$",
            dict(color=color_of(0.6 * max_tension, max_tension), lw=5),
        ),
        (rf"below $\tau_t$ = {_fmt(tau_threshold)} N", dict(color=(0.55,) * 3, lw=3)),
        ("slack, 0 N", dict(color=(0.35,) * 3, lw=2, ls=(0, (2, 1.5)))),
    ]
    keys = figure.add_axes((0.0, 0.02, 1.0, 0.3))
    keys.set_axis_off()
    keys.set_xlim(0.0, 1.0)
    keys.set_ylim(-0.5, len(rows) - 0.5)
    for k, (name, style) in enumerate(rows):
        y = len(rows) - 1 - k
        lw = style.pop("lw") * scale
        keys.plot([0.07, 0.24], [y, y], linewidth=lw, solid_capstyle="butt", **style)
        keys.text(0.3, y, name, va="center", **text)
    return _pixels(figure)


# --- quads --------------------------------------------------------------------


def _png(rgba: np.ndarray) -> bytes:
    import cv2  # OpenCV encodes BGRA

    ok, data = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))
    assert ok
    return data.tobytes()


def quad_gltf(rgba: np.ndarray, width: float) -> tuple[str, float]:
    """(glTF text, height): a quad `width` metres wide, as tall as the image
    keeps its aspect, centred on its frame's origin in the x-y plane, facing
    +z (Drake's frame), textured with `rgba` (H × W × 4 uint8), unlit."""
    height = width * rgba.shape[0] / rgba.shape[1]
    w, h = width / 2.0, height / 2.0
    # glTF is y-up; Drake turns its +y into +z. So the x-y quad of Drake
    # lies in glTF's x-z plane, facing +y.
    position = np.array(
        [[-w, 0, h], [w, 0, h], [w, 0, -h], [-w, 0, -h]], dtype=np.float32
    )
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=np.float32)
    index = np.array([0, 1, 2, 0, 2, 3], dtype=np.uint16)
    blob = position.tobytes() + uv.tobytes() + index.tobytes()
    image = base64.b64encode(_png(rgba)).decode()
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [
            {
                "primitives": [
                    {
                        "attributes": {"POSITION": 0, "TEXCOORD_0": 1},
                        "indices": 2,
                        "material": 0,
                    }
                ]
            }
        ],
        "materials": [
            {
                "pbrMetallicRoughness": {
                    "baseColorTexture": {"index": 0},
                    "metallicFactor": 0.0,
                },
                "alphaMode": "BLEND",
                "doubleSided": True,
                "extensions": {"KHR_materials_unlit": {}},
            }
        ],
        "textures": [{"source": 0, "sampler": 0}],
        # Linear, with mipmaps: legible when drawn smaller than drawn here.
        "samplers": [{"magFilter": 9729, "minFilter": 9987}],
        "images": [{"uri": "data:image/png;base64," + image}],
        "buffers": [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64,"
                + base64.b64encode(blob).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48, "target": 34962},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32, "target": 34962},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12, "target": 34963},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 4,
                "type": "VEC3",
                "min": [-w, 0.0, -h],
                "max": [w, 0.0, h],
            },
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    return json.dumps(doc, separators=(",", ":")), height


def image_quad(rgba: np.ndarray, width: float, name: str) -> tuple[Mesh, float]:
    """(Mesh, height): an in-memory glTF quad of `rgba`, `width` metres wide
    (quad_gltf); `name` (a file name, e.g. "C1.gltf") is what the page's
    comments call it."""
    text, height = quad_gltf(rgba, width)
    return Mesh(InMemoryMesh(mesh_file=MemoryFile(text, ".gltf", name))), height


def set_quad(meshcat, path: str, mesh: Mesh) -> None:
    """SetObject of an image_quad at `path`, its colours kept exact: Drake's
    Meshcat renders with ACES filmic tone mapping, which would grey the
    legend's colours, so the quad's material opts out of it (the glTF's
    scene is the object, its one node the mesh; set before the glTF loads,
    Meshcat applies it once it has)."""
    meshcat.SetObject(path, mesh)
    meshcat.SetProperty(f"{path}/<object>", "children[0].material.toneMapped", False)
