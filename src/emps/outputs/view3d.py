"""PNG picture of a 3D run: a perspective view of the fluid coloured by pressure, beside a
vertical slice through the middle of the tank's width (``SnapshotWriter`` draws these for 3D runs;
``path`` is a file name or a binary file object). The figure has a fixed size; ``box`` ((lo, hi),
the run's fixed view: ``snapshots.view_box``) fixes the axes of both panels, so every picture of a
run has the same frame; without it, the box of the particles shown."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from emps.particles import DUMMY, FLUID, WALL  # noqa: E402


def _box_edges(lo, hi):
    """The 12 edges of an axis-aligned box as pairs of 3D points."""
    c = np.array([[lo[0] if i & 1 == 0 else hi[0], lo[1] if i & 2 == 0 else hi[1], lo[2] if i & 4 == 0 else hi[2]]
                  for i in range(8)])
    return [(c[a], c[b]) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def write_view3d(path, particles, t: float, l0: float, pmax: float, title: str = "",
                 boxes: list[tuple[list[float], list[float]]] = (), box=None) -> None:
    x, kind, p = particles.x, particles.kind, particles.pressure
    fluid = kind == FLUID
    walls = (kind == WALL) | (kind == DUMMY)
    fig = plt.figure(figsize=(13, 5.2), dpi=100)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.25, 1.0), left=0.0, right=0.9, wspace=0.05)
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    xf, pf = x[fluid], p[fluid]
    if len(xf) > 60000:  # keep the picture quick to draw: an even subsample
        sel = np.linspace(0, len(xf) - 1, 60000).astype(int)
        xf, pf = xf[sel], pf[sel]
    sc = ax.scatter(xf[:, 0], xf[:, 1], xf[:, 2], c=pf, cmap="jet", vmin=0, vmax=pmax, s=2, linewidths=0,
                    depthshade=False)
    for lo, hi in boxes:
        for a, b in _box_edges(lo, hi):
            ax.plot(*zip(a, b), color="0.3", lw=0.8)
    if box is None:
        shown = x[walls | fluid] if (walls | fluid).any() else np.zeros((1, 3))
        lo, hi = shown.min(axis=0), shown.max(axis=0)
    else:
        lo, hi = np.asarray(box[0], dtype=np.float64), np.asarray(box[1], dtype=np.float64)
    span = np.maximum(hi - lo, 1e-9)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(span)
    ax.view_init(elev=28, azim=-60)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{title}  t = {t:.3f} s".strip())
    ax2 = fig.add_subplot(grid[0, 1])
    mid = 0.5 * (x[:, 1].min() + x[:, 1].max())
    sl = np.abs(x[:, 1] - mid) < 0.5 * l0 + 1e-12
    size = max(0.5, (72 * 6.0 / max(span[0], 1e-12) * l0) ** 2 * 0.6)
    ax2.scatter(x[walls & sl, 0], x[walls & sl, 2], s=size, c="0.6", marker="s", linewidths=0)
    ax2.scatter(x[fluid & sl, 0], x[fluid & sl, 2], s=size, c=p[fluid & sl], cmap="jet", vmin=0, vmax=pmax,
                linewidths=0)
    ax2.set_aspect("equal")
    ax2.set_xlim(lo[0], hi[0])
    ax2.set_ylim(lo[2], hi[2])
    ax2.set_xlabel("x (m)")
    ax2.set_ylabel("z (m)")
    ax2.set_title(f"slice y = {mid:.3f} m")
    cax = fig.add_axes((0.92, 0.2, 0.012, 0.6))
    fig.colorbar(sc, cax=cax, label="pressure (Pa)")
    fig.savefig(path, format="png")
    plt.close(fig)
