"""PNG pictures of the particles coloured by pressure, like the report's figures."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..particles import DUMMY, FLUID, WALL  # noqa: E402
from .files import atomic_write  # noqa: E402


def write_snapshot(path: Path, particles, t: float, l0: float, pmax: float | None = None, title: str = "") -> None:
    x, kind, p = particles.x, particles.kind, particles.pressure
    d = x.shape[1]
    fluid = kind == FLUID
    walls = (kind == WALL) | (kind == DUMMY)
    if d == 3:  # a slice through the middle of the second axis
        mid = 0.5 * (x[:, 1].min() + x[:, 1].max())
        sl = np.abs(x[:, 1] - mid) < 0.5 * l0 + 1e-12
        fluid &= sl
        walls &= sl
        ax_h, ax_v = 0, 2
    else:
        ax_h, ax_v = 0, 1
    span = np.ptp(x[:, [ax_h, ax_v]], axis=0)
    width = 8.0
    height = max(2.5, min(8.0, width * span[1] / max(span[0], 1e-12))) + 0.6
    fig, ax = plt.subplots(figsize=(width, height), dpi=110)
    size = max(0.5, (72 * width / max(span[0], 1e-12) * l0) ** 2 * 0.6)
    ax.scatter(x[walls, ax_h], x[walls, ax_v], s=size, c="0.6", marker="s", linewidths=0)
    vmax = pmax if pmax else max(1.0, float(np.percentile(p[fluid], 99)) if fluid.any() else 1.0)
    sc = ax.scatter(x[fluid, ax_h], x[fluid, ax_v], s=size, c=p[fluid], cmap="jet", vmin=0, vmax=vmax, linewidths=0)
    fig.colorbar(sc, ax=ax, label="pressure (Pa)", fraction=0.04, pad=0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)" if d == 3 else "y (m)")
    ax.set_title(f"{title}  t = {t:.3f} s".strip())
    fig.tight_layout()
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    atomic_write(path, buf.getvalue())  # a picture is complete or absent
