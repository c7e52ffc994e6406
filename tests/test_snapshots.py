"""The 2D pictures: a picture drawn on the cached background (blitting) has the same pixels as
one drawn by a fresh figure, and the view grows with a splash but never shrinks."""

import io

import numpy as np
from PIL import Image

from emps.outputs.snapshots import SnapshotWriter
from emps.particles import Particles


def _state(l0=0.02, seed=0):
    g = np.stack(np.meshgrid((np.arange(10) + 0.5) * l0, (np.arange(8) + 0.5) * l0, indexing="ij"), -1).reshape(-1, 2)
    wall = np.array([[x, -0.5 * l0] for x in np.arange(-1, 12) * l0] + [[-0.5 * l0, y] for y in np.arange(0, 10) * l0])
    p = Particles.from_blocks(g, wall, np.zeros((0, 2)))
    p.pressure[:] = np.random.default_rng(seed).uniform(0.0, 1000.0, p.n_total)
    return p


def _pixels(path):
    return np.asarray(Image.open(io.BytesIO(path.read_bytes())).convert("RGBA"))


def test_blitted_picture_equals_a_fresh_render(tmp_path):
    a, b = _state(seed=0), _state(seed=1)  # same positions, other pressures: the same view
    w = SnapshotWriter(0.02, 1000.0, "t")
    w.write(tmp_path / "a.png", a, 0.0)  # full render (background made)
    w.write(tmp_path / "b.png", b, 0.5)  # blitted on the background
    w.close()
    fresh = SnapshotWriter(0.02, 1000.0, "t")
    fresh.write(tmp_path / "b_fresh.png", b, 0.5)
    fresh.close()
    assert np.array_equal(_pixels(tmp_path / "b.png"), _pixels(tmp_path / "b_fresh.png"))
    assert not np.array_equal(_pixels(tmp_path / "a.png"), _pixels(tmp_path / "b.png"))  # the colours changed


def test_view_grows_with_a_splash_and_keeps_it(tmp_path):
    w = SnapshotWriter(0.02, 1000.0, "t")
    p = _state()
    w.write(tmp_path / "0.png", p, 0.0)
    top0 = w.ax.get_ylim()[1]
    p.x[0, 1] = 1.0  # a drop far above the walls
    w.write(tmp_path / "1.png", p, 0.1)
    top1 = w.ax.get_ylim()[1]
    p.x[0, 1] = 0.01  # back down: the frame stays as large
    w.write(tmp_path / "2.png", p, 0.2)
    assert top1 > 1.0 > top0 and w.ax.get_ylim()[1] == top1
    assert _pixels(tmp_path / "1.png").shape == _pixels(tmp_path / "2.png").shape
    w.close()
