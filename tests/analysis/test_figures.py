"""analysis.figures: Fig. 6-9 on synthetic runs produce labelled files."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from analysis import figures


def _fake_run(k: int, n: int = 50, m: int = 8):
    """A run-like (meta, signals) pair: smooth signals, offset per run."""
    t = np.arange(n) * 0.04
    u = t / t[-1]
    tau = 5.0 + np.outer(np.sin(3 * u + k), np.ones(m))
    tau[: n // 4, :2] = 0.2 * k
    s_star = np.array([0, 0, 0, -0.39, 0.33, 0])
    o0 = np.array([0.38, -0.19])
    image = o0 + u[:, None] * (s_star[3:5] - o0) + 0.02 * k * np.sin(np.pi * u)[:, None]
    meta = {"scenario": {"tca": {"tau_threshold_N": 1.0}}}
    signals = {
        "t": t,
        "cable_length": 1.0 + 0.1 * np.outer(u, np.arange(m)) + 0.01 * k,
        "cable_velocity_vs": -0.1 * np.outer(1 - u, np.ones(m)),
        "cable_velocity_tca": np.zeros((n, m)),
        "tension_measured": tau,
        "image_point": image,
        "target_visible": np.ones(n, bool),
        "features_desired": s_star,
        "p_WP": np.zeros((n, 3)),
        "quat_WP": np.tile([1.0, 0, 0, 0], (n, 1)),
        "p_WP_hat": np.tile([0.01 * k, 0, 0], (n, 1)),
        "quat_WP_hat": np.tile([1.0, 0, 0, 0], (n, 1)),
    }
    stability = (np.where(u < 0.2 * (k % 2), -1.0, 1.0), (tau >= 1.0).sum(axis=1))
    return (meta, signals), stability


@pytest.fixture(scope="module")
def fake():
    runs, stability = {}, {}
    for k, name in enumerate(figures.EXPERIMENTS):
        runs[name], stability[name] = _fake_run(k)
    return runs, stability


def test_fig6_rows_are_length_velocity_tension(fake):
    runs, _ = fake
    fig = figures.fig6(runs)
    axes = np.array(fig.axes[:12]).reshape(3, 4)
    assert [ax.get_title() for ax in axes[0]] == ["C1", "C2", "C5", "C6"]
    assert axes[0, 0].get_ylabel() == "l1 [m]"
    assert axes[1, 3].get_ylabel() == "l̇6 [cm/s]"
    assert axes[2, 2].get_ylabel() == "τ5 measured [N]"
    assert all(ax.get_xlabel() == "time [s]" for ax in axes[2])
    # Six experiments plus the τ_t line, in one colour per experiment.
    lines = axes[2, 0].get_lines()
    assert len(lines) == 7
    assert lines[3].get_color() == figures.COLORS["E4"]
    plt.close(fig)


def test_fig7_has_the_straight_reference(fake):
    runs, _ = fake
    fig = figures.fig7(runs)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x [normalised image coordinate]"
    assert ax.get_ylabel() == "y [normalised image coordinate]"
    labels = [line.get_label() for line in ax.get_lines()]
    assert "straight line o0 → o*" in labels
    assert ax.yaxis_inverted()  # image y points down
    plt.close(fig)


def test_fig8_bars_translation_and_rotation(fake):
    runs, _ = fake
    fig = figures.fig8(runs)
    assert [ax.get_ylabel() for ax in fig.axes] == [
        "translation error [cm]",
        "rotation error [deg]",
    ]
    assert all(ax.get_xlabel() == "experiment" for ax in fig.axes)
    heights = [p.get_height() for p in fig.axes[0].patches]
    np.testing.assert_allclose(heights, np.arange(6) * 1.0)  # 0.01 k m in cm
    plt.close(fig)


def test_fig9_three_slack_levels(fake):
    runs, stability = fake
    fig = figures.fig9(runs, stability)
    assert len(fig.axes) == 6
    assert fig.axes[0].get_ylabel() == "taut cables (τ_m ≥ τ_t)"
    assert fig.axes[3].get_ylabel() == "Stable (Π > 0)"
    assert all(ax.get_xlabel() == "time [s]" for ax in fig.axes[3:])
    assert [ax.get_title() for ax in fig.axes[:3]] == [
        "Fig. 9a: no slack",
        "Fig. 9b: 4 cm slack",
        "Fig. 9c: 8 cm slack",
    ]
    plt.close(fig)


def test_write_all_writes_png_and_svg(fake, tmp_path):
    runs, stability = fake
    paths = figures.write_all(runs, tmp_path, stability=stability)
    names = sorted(p.name for p in paths)
    assert len(names) == 8
    assert {p.suffix for p in paths} == {".png", ".svg"}
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_subset_of_experiments_is_fine(fake):
    runs, stability = fake
    subset = {"E4": runs["E4"]}
    for fig in (
        figures.fig6(subset),
        figures.fig7(subset),
        figures.fig8(subset),
        figures.fig9(subset, stability),
    ):
        plt.close(fig)
