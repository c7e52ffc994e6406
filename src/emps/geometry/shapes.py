"""Wall geometry of a case beyond boxes (``geometry.walls``; docs/geometry.md): closed shapes
(``solid``), open ones with a fluid side (``surface``), and plane beaches (``slope``,
``geometry.slope``); also the closed shapes that ``geometry.fluid`` fills (kind ``inside``).

Sources, placed by ``geometry.transform.place``:

- 3D: a triangle mesh file, read with trimesh (STL, OBJ, PLY, OFF, GLB/glTF, 3MF, ...): trimesh
  merges the triangle soup of an STL file into an indexed mesh, whose edges give the watertight
  and winding-consistency checks below without code of emps's own;
- 2D: a polyline, its points ``[[x, z], ...]`` in the case file or a CSV file of two columns x, z
  (lines starting with ``#`` and one header line of text are skipped). A ``solid`` polyline is
  closed (its last point joins its first).

Checks (``ValueError`` with one line, which the case schema reports under the entry's key): the
file exists and reads as a non-empty mesh or polyline; no zero-area triangle, no repeated point, no
crossing segments; a 3D solid is watertight, consistently wound and outward (positive volume); a
surface oriented by its normals is consistently wound; the placed shape lies inside the tank.

A ``Shape`` answers the queries the lattice needs (``geometry.primitives``): ``inside`` (solids:
winding number above 1/2), ``nearest`` (distance, side), and ``region``: the lattice points a
wall's particles may occupy: a solid's inside, or the band behind a surface, its non-fluid side
within a reach.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from emps.geometry.primitives import nearest, winding_number
from emps.geometry.transform import place

_TOL = 1e-9  #: m per m of tank: a placed shape may touch the tank's faces to rounding


@dataclass(frozen=True)
class Shape:
    """One wall (or fluid) shape in the tank.

    ``pieces``: ``(a [m, 2], b [m, 2])`` segments in 2D or ``(tri [m, 3, 3],)`` in 3D, oriented for
    a surface so that the fluid is on the normals' side (``geometry.primitives``); ``plane``: a
    slope's half space ``(n [d], p [d])``, fluid where ``(x - p) . n > 0``; ``lo``, ``hi`` its
    bounding box (m); ``anchor`` the origin of the lattice its particles are laid on (m)."""

    name: str
    kind: str  #: "solid" or "surface" (a slope is a solid)
    lo: np.ndarray
    hi: np.ndarray
    anchor: np.ndarray
    pieces: tuple | None = None
    plane: tuple | None = None

    def _near_box(self, x, margin):
        return np.all((x > self.lo - margin) & (x < self.hi + margin), axis=1)

    def inside(self, x: np.ndarray) -> np.ndarray:
        """Mask ``[n]`` of the points ``x [n, d]`` inside a solid (False for a surface)."""
        if self.plane is not None:
            n, p = self.plane
            return (x - p) @ n < 0.0
        out = np.zeros(len(x), dtype=bool)
        if self.kind == "solid":
            sel = self._near_box(x, 0.0)
            out[sel] = np.abs(winding_number(x[sel], self.pieces)) > 0.5
        return out

    def distance(self, x: np.ndarray, within: float) -> tuple[np.ndarray, np.ndarray]:
        """(distance ``[n]`` m, side ``[n]``: +1 fluid side, -1 behind, 0 on it) of the points to
        the shape's boundary; points farther than ``within`` (m) from its bounding box get inf."""
        if self.plane is not None:
            n, p = self.plane
            s = (x - p) @ n
            return np.abs(s), np.sign(s)
        dist, side = np.full(len(x), np.inf), np.ones(len(x))
        sel = self._near_box(x, within)
        dist[sel], side[sel] = nearest(x[sel], self.pieces)
        return dist, side

    def region(self, x: np.ndarray, reach: float) -> np.ndarray:
        """Mask of the points a wall's particles may occupy: inside a solid, or behind a surface
        (its non-fluid side) within ``reach`` (m) of it."""
        if self.kind == "solid":
            return self.inside(x)
        dist, side = self.distance(x, reach)
        return (side < 0) & (dist <= reach)


# -- reading --------------------------------------------------------------------------------------
def _file(path: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"file '{path}' does not exist" + ("" if not p.exists() else " (or is not a file)"))
    return p


@functools.lru_cache(maxsize=32)
def _read_mesh(path: str, mtime_ns: int, size: int):
    import trimesh

    try:
        m = trimesh.load(path, force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds on a bad file
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ValueError(f"file '{path}' cannot be read as a triangle mesh: {why}") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ValueError(f"file '{path}' holds no triangles (not a mesh file trimesh can read?)")
    return m


def read_mesh(path: str):
    """The trimesh mesh of a file (cached per file version)."""
    p = _file(path)
    st = p.stat()
    return _read_mesh(str(p), st.st_mtime_ns, st.st_size)


def read_polyline(path: str) -> np.ndarray:
    """The points ``[n, 2]`` of a CSV polyline file."""
    p = _file(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"file '{path}' cannot be read: {e}") from None
    rows, header_seen = [], False
    for number, row in enumerate(csv.reader(lines), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        try:
            vals = [float(v) for v in row if v.strip()]
        except ValueError:
            if rows or header_seen:
                raise ValueError(f"file '{path}' line {number}: expected two numbers x, z") from None
            header_seen = True
            continue
        if len(vals) != 2 or not all(np.isfinite(vals)):
            raise ValueError(f"file '{path}' line {number}: expected two finite numbers x, z")
        rows.append(vals)
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


# -- checks ----------------------------------------------------------------------------------------
def _segments(points: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    a = points if closed else points[:-1]
    b = np.roll(points, -1, axis=0) if closed else points[1:]
    return np.ascontiguousarray(a), np.ascontiguousarray(b)


def _check_polyline(points: np.ndarray, closed: bool) -> None:
    need = 3 if closed else 2
    if len(points) < need:
        raise ValueError(f"a {'closed' if closed else 'open'} polyline needs at least {need} points, got {len(points)}")
    a, b = _segments(points, closed)
    length = np.linalg.norm(b - a, axis=1)
    scale = max(1.0, float(np.abs(points).max()))
    if np.any(length <= _TOL * scale):
        k = int(np.argmax(length <= _TOL * scale))
        raise ValueError(f"polyline is degenerate: points {k} and {(k + 1) % len(points)} coincide")
    # two segments that are not neighbours must not touch (a crossing or a fold-back)
    m = len(a)
    for i in range(m):
        j = np.arange(i + 2, m)
        if closed and i == 0:
            j = j[j != m - 1]
        if len(j) == 0:
            continue
        if np.any(_segments_touch(a[i], b[i], a[j], b[j])):
            k = int(j[np.argmax(_segments_touch(a[i], b[i], a[j], b[j]))])
            raise ValueError(f"polyline is degenerate: segment {i} crosses segment {k}")
    if closed:
        area = 0.5 * np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1])
        if abs(area) <= _TOL * scale**2:
            raise ValueError("closed polyline is degenerate: it encloses no area")
    # consecutive segments folding back onto each other
    d = b - a
    u = d / length[:, None]
    turn = np.einsum("ij,ij->i", u[:-1], u[1:]) if not closed else np.einsum("ij,ij->i", u, np.roll(u, -1, 0))
    if np.any(turn <= -1 + 1e-12):
        raise ValueError("polyline is degenerate: it folds back onto itself")


def _segments_touch(p, q, a, b) -> np.ndarray:
    """Whether segment [p, q] meets each of the segments [a, b] ``[m, 2]`` (closed segments)."""
    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    o1, o2 = orient(p, q, a), orient(p, q, b)
    o3, o4 = orient(a, b, p), orient(a, b, q)
    proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    # collinear pieces meet only if they overlap
    col = (o1 == 0) & (o2 == 0)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    overlap = np.all((np.maximum(np.minimum(p, q), lo) <= np.minimum(np.maximum(p, q), hi)), axis=-1)
    return np.where(col, overlap, proper)


def _check_mesh(m, kind: str, what: str) -> None:
    if np.any(m.area_faces <= 0.0):
        raise ValueError(f"{what}: {int((m.area_faces <= 0).sum())} of its triangles have zero area (degenerate)")
    if kind == "solid":
        if not m.is_watertight:
            raise ValueError(f"{what}: is not watertight (a solid must be a closed surface; use kind = \"surface\" "
                             "and fluid_side for an open one)")
        if not m.is_winding_consistent:
            raise ValueError(f"{what}: its triangles' normals are inconsistent (some face in, some out)")
        if m.volume <= 0:
            raise ValueError(f"{what}: its normals point inward (negative volume {m.volume:.3g}); flip them")
    elif not m.is_winding_consistent:
        raise ValueError(f"{what}: its triangles' normals are inconsistent (neighbouring triangles wound in "
                         "opposite senses), so its fluid side is not defined")


def _in_tank(lo, hi, tank, what: str) -> None:
    tol = _TOL * max(1.0, max(tank))
    if np.any(lo < -tol) or np.any(hi > np.asarray(tank) + tol):
        raise ValueError(f"{what} spans {np.round(lo, 6).tolist()}..{np.round(hi, 6).tolist()}, "
                         f"outside the tank {list(tank)}")


# -- building --------------------------------------------------------------------------------------
def source_shape(entry, dim: int, tank, kind: str, fluid_side=None, name: str = "") -> Shape:
    """The placed shape of a ``geometry.walls`` entry (``solid`` or ``surface``) or of a
    ``geometry.fluid`` entry of kind ``inside`` (``kind = "solid"``)."""
    what = f"file '{entry.file}'" if entry.file is not None else "polyline"
    scale, rotation, translation = entry.placement
    if dim == 2:
        pts = read_polyline(entry.file) if entry.file is not None else np.asarray(entry.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError("points must be [x, z] pairs")
        pts = place(pts, scale, rotation, translation)
        _check_polyline(pts, closed=kind == "solid")
        pieces = _segments(pts, closed=kind == "solid")
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        m = read_mesh(entry.file)
        _check_mesh(m, kind, what)
        verts = place(np.asarray(m.vertices), scale, rotation, translation)
        pieces = (np.ascontiguousarray(verts[np.asarray(m.faces)]),)  # (scales are positive: no mirroring)
        lo, hi = verts.min(axis=0), verts.max(axis=0)
    _in_tank(lo, hi, tank, f"{what} as placed")
    shape = Shape(name, kind, lo, hi, lo.copy(), pieces)
    if kind == "surface" and fluid_side != "normals":
        _, side = shape.distance(np.asarray([fluid_side], dtype=np.float64), np.inf)
        if side[0] == 0:
            raise ValueError(f"fluid_side {list(fluid_side)} lies on the surface; give a point in the fluid")
        if side[0] < 0:
            shape = Shape(name, kind, lo, hi, lo.copy(), _reversed(pieces))
    return shape


def _reversed(pieces: tuple) -> tuple:
    """The same pieces with their normals turned round."""
    if len(pieces) == 2:
        return pieces[1], pieces[0]
    return (np.ascontiguousarray(pieces[0][:, ::-1]),)
