"""A real browser opens a replay: Debian's headless Chromium draws a
recording.html from a file:// URL (software WebGL). The screenshot of a
plant demo of ACROBOT and of a 3 m robot (CAROCA, on fixed inputs) must show
the scene, the magenta platform, the whole frame, the cable labels (white,
with dark text, where label_positions puts them), the legend (the colour
bar's five colours in its box) and the time readout (its digits read back
from the picture, a time of the replay). The screenshots are kept in the
test's temporary folder (shot.png).

Chromium comes from Debian's `chromium` package, which .ci/run installs.
Without it the test is skipped, except under CI (CI set), where it fails.
"""

import os
import shutil
import signal
import subprocess

import cv2
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.model.robot import load_robot
from cdpr_drake.simulation.plant_demo import run
from cdpr_drake.systems.meshcat_text import glyph_image, label_image
from cdpr_drake.systems.visualizer import (
    PLATFORM_RGBA,
    add_visualizer,
    frame_box,
    frame_view,
    hud_boxes,
    label_positions,
    make_meshcat,
    start_recording,
    write_recording,
)
from tests.systems.meshcat_page import hud_pixels, object_paths, project

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None
)

# These machines have no network: without the background-networking flags
# Chromium keeps trying to reach it.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
    "--disable-quic",
    "--hide-scrollbars",
]

WIDTH, HEIGHT = 800, 600


def screenshot(html, tmp_path, budget_ms):
    """Chromium's screenshot of a local page, as an H × W × 3 RGB array.

    Keep budget_ms shorter than the recording: in Chromium 156, a virtual
    time budget that outlasts the Meshcat animation hangs about one run in
    four (the animation stops at its end and virtual time stalls), while a
    budget inside it has not hung in 24 tries.
    """
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it)")
        pytest.skip("needs Debian's chromium (apt-get install chromium)")
    png = tmp_path / "shot.png"
    command = [
        CHROMIUM,
        *CHROMIUM_FLAGS,
        f"--user-data-dir={tmp_path / 'profile'}",
        # Virtual time runs the page's timers and animation without waiting.
        f"--virtual-time-budget={budget_ms}",
        f"--window-size={WIDTH},{HEIGHT}",
        f"--screenshot={png}",
        html.resolve().as_uri(),
    ]
    # Its own session, so that a hung Chromium goes with all its children.
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        log, _ = process.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        log, _ = process.communicate()
        pytest.fail(f"chromium hung; it said:\n{log[-2000:]}")
    assert png.exists(), f"no screenshot; chromium said:\n{log[-2000:]}"
    bgr = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert bgr is not None and bgr.shape[:2] == (HEIGHT, WIDTH)
    return bgr[:, :, ::-1].astype(int)


def platform_pixels(rgb) -> int:
    """Pixels of the platform's magenta: red and blue high, green low. The
    lighting shades it, so the test is on the ratio, not the value."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(np.sum((r > 100) & (b > 100) & (g < 0.5 * np.minimum(r, b))))


def shows_the_legend(rgb, max_tension, tau_threshold) -> dict:
    """Pixels of each of the colour bar's five stops (blue, cyan, green,
    yellow, red, within 40 a channel) inside the legend's box."""
    left, top, right, bottom = hud_pixels(
        hud_boxes(max_tension, tau_threshold)["legend"], WIDTH, HEIGHT
    )
    box = rgb[top:bottom, left:right]
    stops = {
        "blue": (0, 0, 255),
        "cyan": (0, 255, 255),
        "green": (0, 255, 0),
        "yellow": (255, 255, 0),
        "red": (255, 0, 0),
    }
    return {
        name: int(np.sum(np.all(np.abs(box - c) <= 40, axis=2)))
        for name, c in stops.items()
    }


def read_the_readout(rgb, max_tension, tau_threshold) -> str:
    """The time readout's digits read from the picture: each digit cell
    against the ten glyphs drawn at its size on white (best correlation),
    or a blank; "?" where none matches well."""
    cells = hud_boxes(max_tension, tau_threshold)["digits"]
    grey = rgb.mean(axis=2)
    text = ""
    for k, cell in enumerate(cells):
        left, top, right, bottom = hud_pixels(cell, WIDTH, HEIGHT)
        patch = grey[top:bottom, left:right]
        if patch.min() > 180:
            text += " "
        else:
            scores = []
            for v in range(10):
                glyph = glyph_image(str(v)).astype(float)
                ink = glyph[..., 3] / 255.0 * (255.0 - glyph[..., :3].mean(axis=2))
                ink = cv2.resize(ink, patch.shape[::-1], interpolation=cv2.INTER_AREA)
                a, b = ink - ink.mean(), (255.0 - patch) - (255.0 - patch).mean()
                scores.append(
                    float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))
                )
            best = int(np.argmax(scores))
            text += str(best) if scores[best] > 0.6 else "?"
        if k == 3:
            text += "."
    return text


def shows_the_labels(rgb, robot, view) -> list:
    """For each cable label: (white pixels, dark pixels) in its box, where
    label_positions puts it in the picture."""
    images = [label_image(f"C{i + 1}") for i in range(robot.num_cables)]
    aspects = [im.shape[1] / im.shape[0] for im in images]
    where, _ = label_positions(robot.p_WA, *view, aspects)
    uv = project(where, *view, WIDTH, HEIGHT)
    from cdpr_drake.systems.visualizer import LABEL_HEIGHT

    h = LABEL_HEIGHT * HEIGHT
    out = []
    for (u, v), aspect in zip(uv, aspects, strict=True):
        # The middle of the label: its rounded corners left out.
        w2, h2 = 0.35 * aspect * h, 0.35 * h
        box = rgb[int(v - h2) : int(v + h2), int(u - w2) : int(u + w2)]
        white = int(np.sum(box.min(axis=2) > 240))
        dark = int(np.sum(box.max(axis=2) < 120))
        out.append((white / box[..., 0].size, dark / box[..., 0].size))
    return out


def check_the_replay(rgb, robot, view, tau_threshold, duration, fps=25.0):
    assert rgb.std() > 10.0, "the page is blank"
    n = platform_pixels(rgb)
    assert n > 100, f"the platform is not drawn ({n} magenta pixels)"
    legend = shows_the_legend(rgb, robot.max_tension, tau_threshold)
    # The ends are half bands (and τ_t's mark is near the blue one).
    assert min(legend.values()) > 10 and sum(legend.values()) > 300, legend
    text = read_the_readout(rgb, robot.max_tension, tau_threshold)
    t = float(text)  # no "?": every digit read
    assert 0.0 <= t <= duration + 1e-9, text
    assert abs(t * fps - round(t * fps)) < 1e-6, f"{text}: not a frame's time"
    for i, (white, dark) in enumerate(shows_the_labels(rgb, robot, view)):
        # Meshcat's background is darker than 240 everywhere.
        assert white > 0.4 and dark > 0.015, (f"C{i + 1}", white, dark)
    assert np.mean(rgb[HEIGHT // 2 :].min(axis=2) > 240) < 0.01
    # The whole frame is in the picture, its top corners inside, and its
    # uprights drawn up to near the top (at 0.8 of the height: the labels
    # may cover the corners).
    lo, hi = frame_box(robot.p_WA, 0.045)
    xy = [(x, y) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
    top = project([[x, y, hi[2]] for x, y in xy], *view, WIDTH, HEIGHT)
    assert np.all((top >= 0) & (top < [WIDTH, HEIGHT])), top
    for u, v in project([[x, y, 0.8 * hi[2]] for x, y in xy], *view, WIDTH, HEIGHT):
        near = rgb[int(v) - 3 : int(v) + 4, int(u) - 3 : int(u) + 4]
        assert np.sum(near.max(axis=2) < 110) > 2, ("no frame upright at", u, v)


def test_platform_colour_is_magenta():
    # The pixel test below relies on it.
    c = PLATFORM_RGBA
    assert c.r() > 0.7 and c.b() > 0.7 and c.g() < 0.2


def test_recording_draws_in_headless_chromium(tmp_path):
    out = tmp_path / "demo"
    run(PlantDemoConfig(duration_s=2.0, log_rate_hz=50.0), out)
    rgb = screenshot(out / "recording.html", tmp_path, budget_ms=1200)
    # Meshcat's background is a grey gradient: the scene adds dark lines.
    assert np.sum(rgb.max(axis=2) < 60) > 500, "no frame or cables drawn"
    robot = load_robot()
    view = frame_view(*frame_box(robot.p_WA, 0.045))
    check_the_replay(rgb, robot, view, 1.0, 2.0)


def test_a_3m_robot_in_headless_chromium(tmp_path):
    # CAROCA: 3.3 m tall, 6.4 m long. On fixed inputs: C1 slack, C2 below
    # τ_t, the others taut from 0.3 to 1 of the largest tension.
    robot = load_robot("caspr:tests/data/caspr/CAROCA")
    p_WA = np.asarray(robot.p_WA)
    X_WP = RigidTransform([0.0, 0.0, 0.5 * p_WA[:, 2].max()])
    tau = np.linspace(0.3, 1.0, robot.num_cables) * robot.max_tension
    tau[0], tau[1] = 0.0, 0.5
    builder = DiagramBuilder()
    pose = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_WP)))
    tension = builder.AddSystem(ConstantVectorSource(tau))
    meshcat = make_meshcat()
    add_visualizer(
        builder, meshcat, robot, pose.get_output_port(), tension.get_output_port()
    )
    simulator = Simulator(builder.Build())
    start_recording(meshcat)
    simulator.AdvanceTo(2.0)
    html = write_recording(meshcat, tmp_path / "recording.html")
    paths = object_paths(html.read_text(encoding="utf-8"))
    assert {f"/cdpr/labels/C{i + 1}" for i in range(8)} <= paths
    rgb = screenshot(html, tmp_path, budget_ms=1200)
    view = frame_view(*frame_box(robot.p_WA, 0.045))
    check_the_replay(rgb, robot, view, 1.0, 2.0)
