"""An animation of a finished (or stopped) run, from its VTU frames: ``emps animate RUN_DIR``.

    write_animation(Path("runs/dambreak"))           # -> runs/dambreak/animation.mp4

The frames are those listed in ``particles.pvd`` (one per ``output.vtu_interval``), in order,
with their times. Every frame has the same pixel size, axes and colour scale:

- view: 2D runs as they are; 3D runs as a side view (x-z projection, seen from -y: the fluid
  nearest the viewer drawn on top; the side walls are left out, the floor, end walls and obstacles
  drawn). The axes are fixed for the whole animation: the box of every particle of every frame,
  grown by l0/2 (so a splash is never cut off and nothing moves the frame);
- colour: pressure, a fixed scale from 0 to rho g H of the run (rho and g from the run's
  ``summary.json`` parameters, H the top of the fluid in the first frame, as the PNG pictures);
  when the run has no readable ``summary.json``, 0 to the 99th percentile of the fluid pressures
  of all frames (at least 1 Pa);
- label: the case name and the time of the frame.

Drawing reuses one small figure: the fixed parts (axes, colour bar, walls) are rendered once into
a background, and each frame restores it and draws only the fluid and the label (blitting), so
the dam break's 31 frames take about a second. Encoding is done by libraries: MP4 (H.264, yuv420p,
which standard players open) through the ffmpeg that imageio-ffmpeg bundles, or, when
imageio-ffmpeg is not installed or the file name ends in ``.gif``, a looping GIF through Pillow.
The file is written under a temporary name and renamed, so it is complete or absent.

Bad input (no such folder, no frames, an unreadable frame, a bad ``--out`` or ``--fps``) raises
``CaseError`` with one line; the CLI exits 2.
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from emps.errors import CaseError
from emps.outputs import runfolder as rf

#: fluid particles drawn per frame at most (an even subsample beyond: large 3D runs stay quick)
MAX_DRAWN = 60000
#: frame width in pixels (the height follows the view's aspect ratio, both multiples of 16)
WIDTH_PX = 640
DPI = 100
FORMATS = (".mp4", ".gif")


def mp4_available() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def read_pvd(run_dir: Path) -> list[tuple[float, Path]]:
    """(time, VTU path) of every frame listed in ``run_dir/particles.pvd``, in time order."""
    pvd = Path(run_dir) / rf.PVD
    if not pvd.is_file():
        raise CaseError(f"RUN_DIR '{run_dir}': no particles.pvd (the run wrote no VTU frames: is it a run folder, "
                        "with output.vtu = true?)")
    try:
        root = ET.parse(pvd).getroot()
        frames = [(float(ds.get("timestep")), Path(run_dir) / ds.get("file")) for ds in root.iter("DataSet")]
    except (ET.ParseError, OSError, TypeError, ValueError) as e:
        raise CaseError(f"'{pvd}': not a readable particles.pvd ({e})") from None
    if not frames:
        raise CaseError(f"'{pvd}': lists no VTU frame")
    return sorted(frames, key=lambda f: f[0])


def _read_frame(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions ``[n, 3]``, kind ``[n]``, pressure ``[n]``) of one VTU frame."""
    from emps.outputs.vtu import read_vtu_points

    try:
        x, fields = read_vtu_points(path)
        kind, p = np.asarray(fields["kind"]), np.asarray(fields["pressure"], dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3 or len(kind) != len(x) or len(p) != len(x):
            raise ValueError("arrays of different lengths")
    except (OSError, ET.ParseError, KeyError, ValueError, TypeError) as e:
        raise CaseError(f"VTU frame '{path}': cannot be read ({type(e).__name__}: {e})") from None
    return x, kind, p


def _run_parameters(run_dir: Path) -> dict | None:
    try:
        s = json.loads((Path(run_dir) / rf.SUMMARY).read_text(encoding="utf-8"))
        return s["parameters"] if isinstance(s.get("parameters"), dict) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _even16(px: float) -> int:
    return max(16, int(round(px / 16.0)) * 16)


class _Frames:
    """The frames of a run, read once: positions on the drawn axes, kinds, pressures, and the
    fixed view and scale of the animation."""

    def __init__(self, run_dir: Path):
        from emps.particles import DUMMY, FLUID, WALL

        self.entries = read_pvd(run_dir)
        params = _run_parameters(run_dir)
        raw = [_read_frame(path) for _, path in self.entries]
        flat = not any(np.ptp(x[:, 2]) > 0 for x, _, _ in raw if len(x))  # (a run folder without its parameters)
        dim = int((params or {}).get("case", {}).get("dim", 2 if flat else 3))
        self.dim = dim
        self.name = str((params or {}).get("case", {}).get("name", Path(run_dir).resolve().name))
        try:
            l0 = float(params["resolution"]["l0"])
        except (TypeError, KeyError, ValueError):
            l0 = None
        ah, av = (0, 1) if dim == 2 else (0, 2)
        self.axes = (ah, av)
        self.fluid, self.walls = [], None
        lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
        for k, (x, kind, p) in enumerate(raw):
            ok = np.isfinite(x).all(axis=1)
            fl = ok & (kind == FLUID)
            xf, pf = x[fl], p[fl]
            if dim == 3 and len(xf):  # painter's order for the view from -y: far (large y) first
                order = np.argsort(-xf[:, 1], kind="stable")
                xf, pf = xf[order], pf[order]
            if len(xf) > MAX_DRAWN:
                sel = np.linspace(0, len(xf) - 1, MAX_DRAWN).astype(int)
                xf, pf = xf[sel], pf[sel]
            self.fluid.append((np.ascontiguousarray(xf[:, [ah, av]]), pf))
            shown = x[ok]
            if len(shown):
                lo = np.minimum(lo, shown[:, [ah, av]].min(axis=0))
                hi = np.maximum(hi, shown[:, [ah, av]].max(axis=0))
            if k == 0:
                wl = ok & ((kind == WALL) | (kind == DUMMY))
                if dim == 3 and params is not None:  # the side walls would hide the fluid: left out
                    try:
                        width = float(params["geometry"]["tank"][1])
                        wl &= (x[:, 1] > 0.0) & (x[:, 1] < width)
                    except (KeyError, IndexError, TypeError, ValueError):
                        pass
                self.walls = x[wl][:, [ah, av]]
                if l0 is None:  # the smallest spacing between fluid particles, roughly
                    l0 = _spacing(xf[:, [ah, av]] if len(xf) else x[ok][:, [ah, av]])
                self.pmax = self._scale(params, xf, av, l0)
        if not np.isfinite(lo).all():
            lo, hi = np.zeros(2), np.ones(2)
        self.l0 = l0
        self.lo, self.hi = lo - 0.5 * l0, np.maximum(hi + 0.5 * l0, lo + l0)
        if params is None or self.pmax is None:  # no parameters: the frames' 99th percentile
            allp = np.concatenate([pf for _, pf in self.fluid]) if self.fluid else np.zeros(0)
            allp = allp[np.isfinite(allp)]
            self.pmax = max(1.0, float(np.percentile(allp, 99))) if len(allp) else 1.0

    @staticmethod
    def _scale(params, xf, av, l0) -> float | None:
        """rho g H: H the top of the fluid in the first frame plus l0/2 (as the PNG pictures)."""
        if params is None or not len(xf):
            return None
        try:
            rho = float(params["fluid"]["density"])
            g = float(np.linalg.norm(np.asarray(params["fluid"]["gravity"], dtype=np.float64)))
        except (KeyError, TypeError, ValueError):
            return None
        top = float(xf[:, av].max()) + 0.5 * l0
        v = rho * g * top
        return v if math.isfinite(v) and v > 0 else None


def _spacing(pts: np.ndarray) -> float:
    if len(pts) < 2:
        return 1.0
    span = float(np.ptp(pts, axis=0).max())
    return max(span / math.sqrt(len(pts)), 1e-9)


class _Painter:
    """One small Agg figure drawn by blitting: ``frame(k)`` returns the RGB pixels of frame k."""

    def __init__(self, fr: _Frames):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fr = fr
        ah, av = fr.axes
        span = fr.hi - fr.lo
        aspect = float(span[1] / max(span[0], 1e-12))
        # axes 76 % of the width (the colour bar beside), 80 % of the height (labels below, title above)
        w = WIDTH_PX
        h = _even16(min(2.0 * w, max(0.3 * w, w * 0.76 * aspect / 0.80)))
        self.size = (w, h)
        fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.10, 0.10, 0.74, 0.80))
        cax = fig.add_axes((0.87, 0.15, 0.025, 0.70))
        ax.set_xlim(fr.lo[0], fr.hi[0])
        ax.set_ylim(fr.lo[1], fr.hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_autoscale_on(False)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)" if fr.dim == 2 else "z (m)  (side view, x-z projection)")
        canvas.draw()  # the axes' final box, for the marker size
        px_per_m = ax.get_window_extent().width / max(float(span[0]), 1e-12)
        size = max(0.3, (0.95 * fr.l0 * px_per_m * 72.0 / DPI) ** 2)
        if len(fr.walls):
            ax.scatter(fr.walls[:, 0], fr.walls[:, 1], s=1.3 * size, c="0.6", marker="s", linewidths=0)
        self.sc = ax.scatter(np.zeros(0), np.zeros(0), s=size, c=np.zeros(0), cmap="jet", vmin=0.0, vmax=fr.pmax,
                             marker="s", linewidths=0, animated=True)
        fig.colorbar(self.sc, cax=cax, label="pressure (Pa)")
        self.label = ax.text(0.5, 1.02, "", transform=ax.transAxes, ha="center", va="bottom", animated=True)
        canvas.draw()
        self.background = canvas.copy_from_bbox(fig.bbox)
        self.fig, self.ax, self.canvas = fig, ax, canvas

    def frame(self, k: int) -> np.ndarray:
        fr = self.fr
        xy, p = fr.fluid[k]
        self.sc.set_offsets(xy if len(xy) else np.zeros((0, 2)))
        self.sc.set_array(p)
        self.label.set_text(f"{fr.name}   t = {fr.entries[k][0]:.3f} s")
        self.canvas.restore_region(self.background)
        self.ax.draw_artist(self.sc)
        self.ax.draw_artist(self.label)
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[:, :, :3])


def _check_out(path: Path) -> str:
    fmt = path.suffix.lower()
    if fmt not in FORMATS:
        raise CaseError(f"--out '{path}': the animation must be a .mp4 or .gif file")
    if fmt == ".mp4" and not mp4_available():
        raise CaseError(f"--out '{path}': MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                        "use a .gif name instead")
    if not path.parent.is_dir():
        raise CaseError(f"--out '{path}': the folder '{path.parent}' does not exist")
    return fmt


def write_animation(run_dir: Path, path: Path | None = None, fps: float = 10.0) -> Path:
    """Write the animation of the run in ``run_dir`` (module docstring) to ``path`` (default
    ``run_dir/animation.mp4``, or ``animation.gif`` without imageio-ffmpeg); returns the path."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CaseError(f"RUN_DIR '{run_dir}': no such folder")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (0 < fps <= 100):
        raise CaseError(f"--fps {fps}: must be a number of frames per second above 0 and at most 100")
    path = Path(path) if path is not None else run_dir / rf.ANIMATIONS[0 if mp4_available() else 1]
    fmt = _check_out(path)
    fr = _Frames(run_dir)
    painter = _Painter(fr)
    tmp = path.with_name(f".{path.stem}.part{path.suffix}")  # (ffmpeg takes the format from the suffix)
    try:
        if fmt == ".mp4":
            _write_mp4(tmp, painter, len(fr.entries), fps)
        else:
            _write_gif(tmp, painter, len(fr.entries), fps)
        os.replace(tmp, path)
    except OSError as e:
        raise CaseError(f"--out '{path}': cannot write the animation: {e.strerror or e}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _write_mp4(path: Path, painter: _Painter, n: int, fps: float) -> None:
    import imageio_ffmpeg

    w, h = painter.size
    gen = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                      pix_fmt_out="yuv420p", quality=7, macro_block_size=16,
                                      ffmpeg_log_level="error", output_params=["-movflags", "+faststart"])
    gen.send(None)
    try:
        for k in range(n):
            gen.send(painter.frame(k))
    except (BrokenPipeError, RuntimeError) as e:
        raise OSError(f"ffmpeg failed: {e}") from None
    finally:
        gen.close()


def _write_gif(path: Path, painter: _Painter, n: int, fps: float) -> None:
    from PIL import Image

    frames = [Image.fromarray(painter.frame(k)).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
              for k in range(n)]
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=max(10, round(1000.0 / fps)),
                   loop=0, optimize=False)


# -- the command line ---------------------------------------------------------------------------
def add_arguments(parser) -> None:
    """``emps animate RUN_DIR [--out FILE] [--fps N]``."""
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (with particles.pvd and vtu/)")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help="the animation file, .mp4 or .gif (default RUN_DIR/animation.mp4, or .gif without "
                             "imageio-ffmpeg)")
    parser.add_argument("--fps", metavar="N", type=float, default=10.0, help="frames per second (default 10)")


def command(args) -> int:
    path = write_animation(Path(args.run_dir), Path(args.out) if args.out else None, args.fps)
    print(f"wrote {path}")
    return 0
