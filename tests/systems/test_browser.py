"""A real browser opens a plant demo's recording.html: Debian's headless
Chromium draws it from a file:// URL (software WebGL) and the screenshot
must show the scene and the magenta platform.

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

from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.simulation.plant_demo import run
from cdpr_drake.systems.visualizer import PLATFORM_RGBA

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


def test_platform_colour_is_magenta():
    # The pixel test below relies on it.
    c = PLATFORM_RGBA
    assert c.r() > 0.7 and c.b() > 0.7 and c.g() < 0.2


def test_recording_draws_in_headless_chromium(tmp_path):
    out = tmp_path / "demo"
    run(PlantDemoConfig(duration_s=2.0, log_rate_hz=50.0), out)
    rgb = screenshot(out / "recording.html", tmp_path, budget_ms=1200)
    assert rgb.std() > 10.0, "the page is blank"
    # Meshcat's background is a grey gradient: the scene adds dark lines.
    assert np.sum(rgb.max(axis=2) < 60) > 500, "no frame or cables drawn"
    n = platform_pixels(rgb)
    assert n > 300, f"the platform is not drawn ({n} magenta pixels)"
