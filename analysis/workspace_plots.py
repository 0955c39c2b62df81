"""Figures of a traced workspace (cdpr_drake.workspace.Workspace): x-y slices
at a few heights and a 3-D scatter of the feasible cell centres, with the
exit points and an optional path. Labelled, SI units, PNG."""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np  # noqa: E402


def _title(workspace) -> str:
    return (
        f"{workspace.kind} of {workspace.robot_name or 'robot'}: "
        f"τ ∈ [{workspace.tau_lb:g}, {workspace.tau_max:g}] N, "
        f"{len(workspace.orientations)} orientation(s), "
        f"volume {workspace.volume:.3g} m³"
    )


def plot_slices(workspace, path_without_suffix, p_WA=None, num_slices=4, path=None):
    """x-y slices at `num_slices` heights spread over the grid. Returns the
    PNG path."""
    ws = workspace
    nz = len(ws.z)
    ks = np.unique(np.linspace(0, nz - 1, min(num_slices, nz) + 2)[1:-1].round())
    ks = ks.astype(int) if len(ks) else np.array([nz // 2])
    fig, axes = plt.subplots(
        1, len(ks), figsize=(4.2 * len(ks), 4.4), squeeze=False, sharey=True
    )
    dx, dy = ws.cell_size[:2]
    extent = [ws.x[0] - dx / 2, ws.x[-1] + dx / 2, ws.y[0] - dy / 2, ws.y[-1] + dy / 2]
    for ax, k in zip(axes[0], ks, strict=True):
        ax.imshow(
            ws.feasible[:, :, k].T,
            origin="lower",
            extent=extent,
            cmap="Greens",
            vmin=0,
            vmax=1.4,
            interpolation="nearest",
        )
        if p_WA is not None:
            ax.plot(p_WA[:, 0], p_WA[:, 1], "k^", ms=5, label="exit points A_i")
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], "r-", lw=1.5, label="path (projected)")
        area = ws.feasible[:, :, k].sum() * dx * dy
        ax.set_title(f"z = {ws.z[k]:.3f} m  (area {area:.3g} m²)", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("y [m]")
    if p_WA is not None or path is not None:
        axes[0, 0].legend(fontsize=8, loc="lower left")
    fig.suptitle(_title(ws) + "  (green: feasible)", fontsize=10)
    out = Path(path_without_suffix).with_suffix(".png")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_3d(workspace, path_without_suffix, p_WA=None, path=None):
    """A 3-D scatter of the feasible cell centres, coloured by height. Returns
    the PNG path."""
    ws = workspace
    pts = ws.points()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if len(pts):
        sc = ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=pts[:, 2], s=6, alpha=0.5)
        fig.colorbar(sc, ax=ax, shrink=0.6, label="z [m]")
    if p_WA is not None:
        ax.scatter(*p_WA.T, c="k", marker="^", s=30, label="exit points A_i")
    if path is not None:
        ax.plot(*path.T, "r-", lw=2, label="path")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    span = np.array(
        [ws.x[-1] - ws.x[0], ws.y[-1] - ws.y[0], ws.z[-1] - ws.z[0]]
    ) + np.asarray(ws.cell_size)
    ax.set_box_aspect(span)
    if p_WA is not None or path is not None:
        ax.legend(fontsize=8, loc="upper left")
    ax.set_title(_title(ws), fontsize=9)
    out = Path(path_without_suffix).with_suffix(".png")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_workspace(workspace, out_dir, p_WA=None, path=None) -> list[Path]:
    """Both figures into out_dir, named after the workspace kind."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = workspace.kind.lower()
    return [
        plot_slices(workspace, out_dir / f"{stem}_slices", p_WA, path=path),
        plot_3d(workspace, out_dir / f"{stem}_3d", p_WA, path=path),
    ]
