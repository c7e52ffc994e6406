"""PNG pictures of the particles coloured by pressure, like the report's figures.

``SnapshotWriter`` keeps one figure for a whole run and only updates the particles, the colours
and the title from one picture to the next (building a matplotlib figure, its colour bar and its
layout costs more than drawing it). The parts that do not change (axes, ticks, colour bar, walls)
are rendered once into a background image; each picture restores it and draws only the fluid and
the title on top ("blitting"), then encodes the PNG. matplotlib is imported on the first picture only.

The view is fixed for the whole run, so that every picture of a run has the same frame (pixel size
and axes) and they can be stacked or played as a film: it is the run's domain box (``domain``, or
derived from the walls: the tank with its wall layers, up to twice the tank height, as
``geometry.lattice.domain_bounds``). A fluid particle outside that box has left the run, so every
particle of the run is always in the picture.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from emps.outputs.files import atomic_write
from emps.particles import DUMMY, FLUID, WALL


def view_box(x: np.ndarray, kind: np.ndarray, l0: float, domain=None) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) ``[d]`` of the fixed view of a run: ``domain`` (the run's domain bounds) if given,
    else the box of the wall (and dummy) particles grown by l0/2 (the tank with its wall layers),
    its top raised to twice the tank height (the top of the side walls), as the domain is; without
    walls, the particles' own box."""
    if domain is not None:
        return np.asarray(domain[0], dtype=np.float64), np.asarray(domain[1], dtype=np.float64)
    walls = (kind == WALL) | (kind == DUMMY)
    pts = x[walls] if walls.any() else x[np.isfinite(x).all(axis=1)]
    if not len(pts):
        return np.zeros(x.shape[1]), np.ones(x.shape[1])
    lo, hi = pts.min(axis=0) - 0.5 * l0, pts.max(axis=0) + 0.5 * l0
    if walls.any():
        hi[-1] = max(hi[-1], 2.0 * hi[-1])  # the side walls' top is the tank height; the domain reaches twice it
    return lo, np.maximum(hi, lo + l0)


class SnapshotWriter:
    """Pictures of one run: ``write(path, particles, t)``; the pressure scale (0 to ``pmax`` Pa,
    or the 99th percentile of the first picture) and the fixed particles are set by the first
    picture, the view (and so the frame size) by ``domain`` ((lo, hi) of the run's domain) or the
    walls of the first picture (``view_box``): one frame for all the pictures of a run."""

    def __init__(self, l0: float, pmax: float | None = None, title: str = "", boxes=(), domain=None):
        self.l0 = l0
        self.pmax = pmax
        self.title = title
        self.boxes = list(boxes)  #: obstacles (min, max) drawn as outlines in 3D pictures
        self.domain = domain
        self.box = None  #: (lo, hi) of the view, fixed at the first picture
        self.fig = None

    def _select(self, particles):
        x, kind = particles.x, particles.kind
        d = x.shape[1]
        fluid = kind == FLUID
        walls = (kind == WALL) | (kind == DUMMY)
        if d == 3:  # a slice through the middle of the second axis
            mid = 0.5 * (x[:, 1].min() + x[:, 1].max())
            sl = np.abs(x[:, 1] - mid) < 0.5 * self.l0 + 1e-12
            fluid &= sl
            walls &= sl
            axes = (0, 2)
        else:
            axes = (0, 1)
        return fluid, walls, axes

    def _setup(self, particles):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        x, p = particles.x, particles.pressure
        fluid, walls, (ah, av) = self._select(particles)
        lo, hi = self.box
        span = np.array([hi[ah] - lo[ah], hi[av] - lo[av]])
        fig, ax = plt.subplots(figsize=self._size(span), dpi=110)
        size = max(0.5, (72 * 8.0 / max(span[0], 1e-12) * self.l0) ** 2 * 0.6)
        ax.scatter(x[walls, ah], x[walls, av], s=size, c="0.6", marker="s", linewidths=0)
        vmax = self.pmax if self.pmax else max(1.0, float(np.percentile(p[fluid], 99)) if fluid.any() else 1.0)
        self.sc = ax.scatter(x[fluid, ah], x[fluid, av], s=size, c=p[fluid], cmap="jet", vmin=0, vmax=vmax,
                             linewidths=0)
        fig.colorbar(self.sc, ax=ax, label="pressure (Pa)", fraction=0.04, pad=0.02)
        ax.set_aspect("equal")
        ax.set_xlim(lo[ah], hi[ah])
        ax.set_ylim(lo[av], hi[av])
        ax.set_autoscale_on(False)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)" if x.shape[1] == 3 else "y (m)")
        self.t_text = ax.set_title(" ")
        fig.tight_layout()
        self.fig, self.ax, self.plt = fig, ax, plt
        self.background, self.view = None, None

    @staticmethod
    def _size(span) -> tuple[float, float]:
        width = 8.0
        return width, round(max(2.5, min(8.0, width * span[1] / max(span[0], 1e-12))) + 0.6, 1)

    def write(self, path: Path, particles, t: float) -> None:
        if self.box is None:
            self.box = view_box(particles.x, particles.kind, self.l0, self.domain)
        if particles.x.shape[1] == 3:  # a perspective view beside the slice (io/view3d.py)
            from emps.outputs.view3d import write_view3d

            if not self.pmax:
                fl = particles.kind == FLUID
                self.pmax = max(1.0, float(np.percentile(particles.pressure[fl], 99)) if fl.any() else 1.0)
            buf = io.BytesIO()
            write_view3d(buf, particles, t, self.l0, self.pmax, self.title, self.boxes, self.box)
            atomic_write(path, buf.getvalue())
            return
        if self.fig is None:
            self._setup(particles)
        fluid, _, (ah, av) = self._select(particles)
        x = particles.x
        xy = x[fluid][:, [ah, av]]
        self.sc.set_offsets(xy)
        self.sc.set_array(particles.pressure[fluid])
        self.t_text.set_text(f"{self.title}  t = {t:.3f} s".strip())
        atomic_write(path, self._render())  # a picture is complete or absent

    def _render(self) -> bytes:
        """The PNG of the figure as it stands: the background (everything but the fluid and the
        title) is rendered once (again only if the view (limits, size) were changed)."""
        from PIL import Image

        fig, ax, canvas = self.fig, self.ax, self.fig.canvas
        view = (tuple(ax.get_xlim()), tuple(ax.get_ylim()), tuple(fig.get_size_inches()))
        if view != self.view:
            title = self.t_text.get_text()
            self.sc.set_visible(False)
            self.t_text.set_text("")  # (an invisible title would be laid out elsewhere: emptied instead)
            canvas.draw()
            self.background = canvas.copy_from_bbox(fig.bbox)
            self.sc.set_visible(True)
            self.t_text.set_text(title)
            self.view = view
        canvas.restore_region(self.background)
        ax.draw_artist(self.sc)
        ax.draw_artist(self.t_text)
        buf = io.BytesIO()
        Image.fromarray(np.asarray(canvas.buffer_rgba())).save(buf, format="png", compress_level=1)
        return buf.getvalue()

    def close(self) -> None:
        if self.fig is not None:
            self.plt.close(self.fig)
            self.fig = None
