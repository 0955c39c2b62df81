"""Fig. 6 and 7 stay legible where two runs coincide: E1 and E2 (no slack,
so the TCA does nothing) are the same curves, and E1 must still show
under E2."""

import matplotlib.colors as mcolors
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from analysis import figures


def _run(n: int = 60, m: int = 8):
    t = np.arange(n) * 0.05
    u = t / t[-1]
    meta = {"scenario": {"tca": {"tau_threshold_N": 1.0}}}
    s_star = np.array([0, 0, 0, -0.39, 0.33, 0])
    o0 = np.array([0.38, -0.19])
    signals = {
        "t": t,
        "cable_length": 1.0 + 0.1 * np.outer(u, np.arange(m)),
        "cable_velocity_vs": -0.1 * np.outer(1 - u, np.ones(m)),
        "cable_velocity_tca": np.zeros((n, m)),
        "tension_measured": 5.0 + np.outer(np.sin(3 * u), np.ones(m)),
        "image_point": o0 + u[:, None] * (s_star[3:5] - o0),
        "target_visible": np.ones(n, bool),
        "features_desired": s_star,
    }
    return meta, signals


def _pixels_of(fig, color: str, tolerance: float = 0.08) -> int:
    """How many pixels of the drawn figure are within `tolerance` of
    `color` in each RGB channel."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    target = np.array(mcolors.to_rgb(color))
    return int(np.all(np.abs(rgb - target) < tolerance, axis=-1).sum())


def test_e1_shows_under_an_identical_e2():
    run = _run()
    for draw in (figures.fig6, figures.fig7):
        fig = draw({"E1": run, "E2": run})
        fig.set_dpi(60)
        e1 = _pixels_of(fig, figures.COLORS["E1"])
        e2 = _pixels_of(fig, figures.COLORS["E2"])
        alone = draw({"E1": run})
        alone.set_dpi(60)
        # E1 keeps a good part of the pixels it has alone, and E2 is drawn.
        assert e1 > 0.3 * _pixels_of(alone, figures.COLORS["E1"]), draw.__name__
        assert e2 > 0, draw.__name__
        plt.close(fig)
        plt.close(alone)
