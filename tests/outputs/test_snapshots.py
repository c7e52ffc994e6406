"""The pictures: a picture drawn on the cached background (blitting) has the same pixels as one
drawn by a fresh figure, and every picture of a run has the same frame (pixel size and axes: the
domain box), a splash above the tank or not, in 2D and 3D."""

import io

import numpy as np
import pytest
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


def test_one_frame_for_every_picture_of_a_run(tmp_path):
    l0 = 0.02
    w = SnapshotWriter(l0, 1000.0, "t")
    p = _state(l0)
    w.write(tmp_path / "0.png", p, 0.0)
    view0 = (w.ax.get_xlim(), w.ax.get_ylim())
    # the domain box from the walls grown by l0/2 (floor centres at -l0/2 from x = -l0 to 11 l0,
    # left wall centres at x = -l0/2 up to y = 9 l0), its top raised to twice the walls' top (9.5 l0)
    assert view0[1] == pytest.approx((-l0, 2 * 9.5 * l0)) and view0[0] == pytest.approx((-1.5 * l0, 11.5 * l0))
    p.x[0, 1] = 0.39  # a splash near the top of the domain
    w.write(tmp_path / "1.png", p, 0.1)
    p.x[0, 1] = 0.01  # back down
    w.write(tmp_path / "2.png", p, 0.2)
    assert (w.ax.get_xlim(), w.ax.get_ylim()) == view0
    assert _pixels(tmp_path / "0.png").shape == _pixels(tmp_path / "1.png").shape == _pixels(tmp_path / "2.png").shape
    w.close()
    # a given domain is used as it is
    w = SnapshotWriter(l0, 1000.0, "t", domain=([-0.1, -0.1], [0.5, 0.3]))
    w.write(tmp_path / "d.png", _state(l0), 0.0)
    assert w.ax.get_xlim() == pytest.approx((-0.1, 0.5)) and w.ax.get_ylim() == pytest.approx((-0.1, 0.3))
    w.close()


def test_3d_pictures_share_one_frame(tmp_path):
    l0 = 0.05
    g = np.stack(np.meshgrid(*[(np.arange(n) + 0.5) * l0 for n in (4, 3, 4)], indexing="ij"), -1).reshape(-1, 3)
    floor = np.stack(np.meshgrid(*[(np.arange(n) + 0.5) * l0 for n in (8, 4)], indexing="ij"), -1).reshape(-1, 2)
    wall = np.c_[floor, np.full(len(floor), -0.5 * l0)]
    wall = np.vstack([wall, [[-0.5 * l0, 0.5 * l0, (k + 0.5) * l0] for k in range(6)]])
    p = Particles.from_blocks(g, wall, np.zeros((0, 3)))
    p.pressure[:] = 500.0
    w = SnapshotWriter(l0, 1000.0, "t")
    w.write(tmp_path / "a.png", p, 0.0)
    box = w.box
    p.x[0, 2] = 0.5  # a splash above the walls
    w.write(tmp_path / "b.png", p, 0.1)
    assert w.box is box and box[1][2] == pytest.approx(2 * 6 * l0)
    assert _pixels(tmp_path / "a.png").shape == _pixels(tmp_path / "b.png").shape
    w.close()
