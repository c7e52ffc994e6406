"""emps animate (outputs/animation.py): an animation of a run's VTU frames, readable by a standard
decoder (Pillow for the GIF, imageio-ffmpeg's ffmpeg for the MP4), with one frame count, one frame
size and one colour scale for the whole run; bad input is a one-line CaseError.

The run folders are made here from synthetic frames (the writers of a real run: ``PvdWriter``,
``summary.json``), so no simulation runs: a splash rises far above the tank in the middle frames,
which would change the frame of a view fitted to each frame.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from emps.errors import CaseError
from emps.outputs import animation
from emps.outputs.animation import _Frames, add_arguments, command, write_animation
from emps.outputs.vtu import PvdWriter
from emps.particles import FLUID, WALL


def _walls_2d(L, H, l0, layers=3):
    pts = []
    for i in range(-layers, int(round(L / l0)) + layers):
        for j in range(-layers, int(round(H / l0))):
            x, y = (i + 0.5) * l0, (j + 0.5) * l0
            if x < 0 or x > L or y < 0:
                pts.append((x, y))
    return np.array(pts)


def make_run(folder: Path, n_frames=31, nx=18, ny=36, l0=0.012, dim=2, summary=True, L=0.864, H=0.48):
    """A dam-break-like run folder: a column nx x ny (x nx in 3D) that slumps, one drop thrown up
    to 0.9 m in the middle frames; pressures hydrostatic in the first frame."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(*[(np.arange(n) + 0.5) * l0 for n in ((nx, ny) if dim == 2 else (nx, 4, ny))],
                             indexing="ij"), -1).reshape(-1, dim)
    walls = _walls_2d(L, H, l0)
    if dim == 3:  # the 2D walls repeated across a width of 4 l0, plus side walls at y < 0 and y > W
        W = 4 * l0
        walls = np.array([(x, (k + 0.5) * l0, z) for x, z in walls for k in range(-3, 7)] +
                         [(x, y, z) for x in np.arange(0.5, 20) * l0 for y in (-0.5 * l0, W + 0.5 * l0)
                          for z in np.arange(0.5, 20) * l0])
    pvd = PvdWriter(folder)
    top = ny * l0
    for k in range(n_frames):
        s = k / max(n_frames - 1, 1)
        xf = g.copy()
        xf[:, 0] *= 1.0 + 2.5 * s
        xf[:, -1] *= 1.0 - 0.6 * s
        if 0.3 < s < 0.7:
            xf[0, -1] = 0.9  # a splash far above the tank
        xf += rng.uniform(-0.1, 0.1, xf.shape) * l0
        p_f = 1000 * 9.8 * np.clip(top - xf[:, -1], 0, None)
        x = np.vstack([xf, walls])
        kind = np.r_[np.full(len(xf), FLUID), np.full(len(walls), WALL)].astype(np.int8)
        pressure = np.r_[p_f, np.zeros(len(walls))]
        pvd.write(0.05 * k, x, {"velocity": np.zeros_like(x), "pressure": pressure, "kind": kind})
    if summary:
        tank = [L, H] if dim == 2 else [L, 4 * l0, H]
        grav = [0.0, -9.8] if dim == 2 else [0.0, 0.0, -9.8]
        (folder / "summary.json").write_text(json.dumps({"status": "completed", "parameters": {
            "case": {"name": "synthetic", "dim": dim}, "resolution": {"l0": l0},
            "fluid": {"density": 1000.0, "gravity": grav}, "geometry": {"tank": tank}}}))
    return folder


def _gif_frames(path):
    with Image.open(path) as im:
        assert im.format == "GIF"
        return [f.convert("RGB") for f in ImageSequence.Iterator(im)]


def _mp4_frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    return meta, frames


def test_gif_has_every_frame_at_one_size(tmp_path):
    run = make_run(tmp_path / "run", n_frames=12)
    out = write_animation(run, tmp_path / "a.gif", fps=5)
    frames = _gif_frames(out)
    assert len(frames) == 12  # one per VTU frame listed in particles.pvd
    assert len({f.size for f in frames}) == 1  # the splash in frames 4-7 does not change the frame
    a, b = (np.asarray(frames[k], dtype=int) for k in (0, 6))
    assert np.abs(a - b).sum() > 0  # the frames differ (the fluid moved)
    with Image.open(out) as im:
        assert im.info["duration"] == 200  # 5 fps
    assert not list(tmp_path.glob(".*part*"))  # the temporary file is gone


@pytest.mark.skipif(not animation.mp4_available(), reason="imageio-ffmpeg is not installed")
def test_default_is_an_mp4_that_ffmpeg_reads_back_with_the_dam_break_budget(tmp_path):
    # the dam break's 31 frames of ~1100 particles (18 x 36 fluid, 3 wall layers): the issue's
    # budget is 3 s on the 2-core machine (the animation runs at the end of every emps run dambreak)
    run = make_run(tmp_path / "run")
    t0 = time.perf_counter()
    out = write_animation(run)
    took = time.perf_counter() - t0
    assert out == run / "animation.mp4"
    meta, frames = _mp4_frames(out)
    assert len(frames) == 31 and meta["fps"] == 10.0
    w, h = meta["size"]
    assert w % 16 == 0 and h % 16 == 0 and all(f.shape == (h, w, 3) for f in frames)  # yuv420p, no rescaling
    assert took < 3.0, took


def test_fixed_scale_from_the_run_and_percentile_without_it(tmp_path):
    run = make_run(tmp_path / "run", n_frames=3)
    fr = _Frames(run)
    assert fr.pmax == pytest.approx(1000 * 9.8 * 36 * 0.012, rel=0.01)  # rho g H, H the first frame's fluid top
    assert fr.lo[1] < 0 and fr.hi[1] > 0.9  # the axes hold every frame's particles, the splash too
    bare = make_run(tmp_path / "bare", n_frames=3, summary=False)
    fb = _Frames(bare)
    allp = np.concatenate([p for _, p in fb.fluid])
    assert fb.pmax == pytest.approx(np.percentile(allp, 99))


def test_3d_run_is_a_side_view_without_the_side_walls(tmp_path):
    run = make_run(tmp_path / "run3", n_frames=4, nx=6, ny=10, dim=3)
    fr = _Frames(run)
    assert fr.dim == 3 and fr.axes == (0, 2)
    assert len(fr.walls) and (fr.walls[:, 0] < 0).any()  # the end walls are drawn
    # the side-wall patches (x in 0..20 l0, z in 0..20 l0 at y outside the tank) are left out:
    # no wall point inside the tank's x-z interior
    inside = (fr.walls[:, 0] > 0) & (fr.walls[:, 0] < 0.864) & (fr.walls[:, 1] > 0)
    assert not inside.any()
    frames = _gif_frames(write_animation(run, tmp_path / "a3.gif"))
    assert len(frames) == 4 and len({f.size for f in frames}) == 1


def _cli(argv):
    p = argparse.ArgumentParser()
    add_arguments(p)
    return command(p.parse_args(argv))


def test_command_line_and_bad_input(tmp_path, capsys):
    run = make_run(tmp_path / "run", n_frames=3)
    assert _cli([str(run), "--out", str(tmp_path / "x.gif"), "--fps", "2"]) == 0
    assert "x.gif" in capsys.readouterr().out and len(_gif_frames(tmp_path / "x.gif")) == 3
    (tmp_path / "empty").mkdir()
    bad_vtu = make_run(tmp_path / "bad", n_frames=2)
    (bad_vtu / "vtu" / "particles_00001.vtu").write_text("<VTKFile")
    cases = [([str(tmp_path / "nosuch")], "no such folder"),
             ([str(tmp_path / "empty")], "no particles.pvd"),
             ([str(run), "--out", str(tmp_path / "x.avi")], ".mp4 or .gif"),
             ([str(run), "--out", str(tmp_path / "no" / "x.gif")], "does not exist"),
             ([str(run), "--fps", "0"], "--fps"),
             ([str(run), "--fps", "nan"], "--fps"),
             ([str(run), "--fps", "1000"], "--fps"),
             ([str(bad_vtu)], "particles_00001.vtu")]
    for argv, what in cases:
        with pytest.raises(CaseError) as e:
            _cli(argv)
        msg = str(e.value)
        assert what in msg and "\n" not in msg, (argv, msg)
    (run / "particles.pvd").write_text("not xml")
    with pytest.raises(CaseError, match="particles.pvd"):
        write_animation(run)
