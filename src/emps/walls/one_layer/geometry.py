"""Walls as geometry: planar convex elements (segments in 2D, polygons in 3D) and their lattices.

An element is the convex region of a plane (a line in 2D) that a wall presents to the fluid:

- its plane ``n . x = o`` with the unit normal ``n`` pointing into the fluid, so the signed
  distance of a point is ``s = n . x - o`` (m, positive on the fluid side);
- its edges, as in-plane half-spaces ``e . x >= c`` (unit ``e`` pointing into the element): two
  end points for a segment, one per side for a polygon. A point "faces" the element when its
  projection lies inside every edge; its distance to the element is
  ``sqrt(s^2 + sum_j max(0, c_j - e_j . x)^2)`` (exact for segments and rectangles, a lower bound
  near the corners of other polygons).

``WallGeometry`` holds the elements of a case and, for the one-layer wall, the lattice of its
wall particles: the first layer (real particles) and the boxes of the removed layers (the virtual
lattice of ``walls.lattice``). ``WallGeometry.tank`` describes the built-in open-top tank;
``add_box_obstacle`` adds a solid axis-aligned box (its five or six faces, its first layer of
particles inside its surface, its removed layers), for cases with obstacles.

Per-particle quantities (distance to each element, facing or not) are computed by the compiled
``walls.one_layer.terms._element_distance`` from the positions at every step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emps.geometry.lattice import cells, tank_shell
from emps.walls.one_layer.tables import box_difference, index_boxes_to_faces


@dataclass(frozen=True)
class Element:
    normal: np.ndarray  #: [d], unit, into the fluid
    offset: float  #: m, plane n . x = offset
    edges: tuple  #: ((e [d], c), ...), in-plane half-spaces e . x >= c
    name: str = ""


def segment(p0, p1, fluid_side, name="") -> Element:
    """A 2D segment from ``p0`` to ``p1`` (m); ``fluid_side`` is any point on the fluid side."""
    p0, p1, q = (np.asarray(v, dtype=np.float64) for v in (p0, p1, fluid_side))
    t = p1 - p0
    length = np.linalg.norm(t)
    if length == 0:
        raise ValueError("a wall segment needs two distinct end points")
    t = t / length
    n = np.array([-t[1], t[0]])
    if n @ (q - p0) < 0:
        n = -n
    return Element(n, float(n @ p0), ((t, float(t @ p0)), (-t, float(-t @ p1))), name)


def polygon(vertices, fluid_side, name="") -> Element:
    """A planar convex polygon in 3D (vertices ``[m, 3]`` in order, m); normal towards ``fluid_side``."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ValueError("a wall polygon needs at least 3 vertices in 3D")
    n = np.cross(v[1] - v[0], v[2] - v[0])
    if np.linalg.norm(n) == 0:
        raise ValueError("wall polygon vertices are collinear")
    n = n / np.linalg.norm(n)
    if abs((v - v[0]) @ n).max() > 1e-9 * max(1.0, np.abs(v).max()):
        raise ValueError("wall polygon vertices are not in one plane")
    if n @ (np.asarray(fluid_side, dtype=np.float64) - v[0]) < 0:
        n = -n
    centre = v.mean(axis=0)
    edges = []
    for j in range(len(v)):
        a, b = v[j], v[(j + 1) % len(v)]
        e = np.cross(n, b - a)
        e = e / np.linalg.norm(e)
        if e @ (centre - a) < 0:
            e = -e
        if ((v - a) @ e).min() < -1e-9 * max(1.0, np.abs(v).max()):
            raise ValueError("wall polygon is not convex")
        edges.append((e, float(e @ a)))
    return Element(n, float(n @ v[0]), tuple(edges), name)


def _box_faces(lo, hi, outward: bool, skip=()) -> list[Element]:
    """Faces of the box [lo, hi] (m): normals outward (obstacle) or inward (tank). In 2D the faces
    are segments, in 3D rectangles. ``skip``: names of faces to leave out ("x-", "z+", ...)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    d = len(lo)
    axes = "xyz"
    centre = 0.5 * (lo + hi)
    out = []
    for k in range(d):
        for side, val in (("-", lo[k]), ("+", hi[k])):
            name = axes[k] + side
            if name in skip:
                continue
            inward = 1.0 if side == "-" else -1.0
            sgn = -inward if outward else inward
            fluid = centre.copy()
            fluid[k] = val + sgn * max(1.0, float(np.abs(hi - lo).max()))
            others = [a for a in range(d) if a != k]
            if d == 2:
                p0, p1 = lo.copy(), hi.copy()
                p0[k] = p1[k] = val
                out.append(segment(p0, p1, fluid, name))
            else:
                a, b = others
                corners = []
                for ua, ub in ((lo[a], lo[b]), (hi[a], lo[b]), (hi[a], hi[b]), (lo[a], hi[b])):
                    c = np.empty(3)
                    c[k], c[a], c[b] = val, ua, ub
                    corners.append(c)
                out.append(polygon(corners, fluid, name))
    return out


@dataclass
class WallGeometry:
    """Elements, first-layer wall particles and virtual (removed-layer) boxes of a case.

    ``virtual`` holds index boxes on the particle lattice (points ``(i + 1/2) l0``) with a flag:
    True when the box only counts in the number density (layers deeper than the pressure-carrying
    ones, the "dummy" layers of the multi-layer wall); ``virtual_offset`` the shift (m, under
    l0/2 per axis) of each box's lattice from the tank's (non-zero for an obstacle off the tank's
    lattice)."""

    dim: int
    l0: float
    elements: list[Element] = field(default_factory=list)
    first_layer: list[np.ndarray] = field(default_factory=list)
    virtual: list[tuple[list[int], list[int], bool]] = field(default_factory=list)
    virtual_offset: list[np.ndarray] = field(default_factory=list)  #: m, shift of each virtual box's lattice

    # -- builders ---------------------------------------------------------------------------------
    @classmethod
    def tank(cls, tank, l0: float, wall_layers: int, total_layers: int) -> WallGeometry:
        """The open-top tank ``[0, L_1] x ... x [0, L_d]`` re-meshed at l0 (as ``geometry.tank_shell``):
        side walls and floor as elements, its first lattice layer as particles, layers
        ``2..wall_layers`` (and ``wall_layers+1..total_layers``, density only) as virtual boxes."""
        d = len(tank)
        n = [cells(t, l0) for t in tank]
        size = np.array(n, dtype=np.float64) * l0
        g = cls(d, l0)
        g.elements = _box_faces(np.zeros(d), size, outward=False, skip=("xyz"[d - 1] + "+",))
        g.first_layer.append(tank_shell(tank, l0, 1)[0])

        def big(layer):  # index box of the tank and its first ``layer`` layers (open top)
            lo = [-layer] * d
            hi = [n[k] - 1 + layer for k in range(d - 1)] + [n[-1] - 1]
            return lo, hi

        g._add_shells(big, wall_layers, total_layers, grow=True)
        return g

    def add_box_obstacle(self, lo, hi, wall_layers: int, total_layers: int, exposed=None) -> None:
        """A solid box ``[lo, hi]`` (m) inside the fluid, re-meshed at l0 on its own lattice
        (cells ``lo + (i + 1/2) l0``, a whole number per axis; ``geometry.obstacles``). ``exposed``:
        per axis, whether the lower and upper faces meet the fluid; by default all do but the
        bottom of a box standing on the floor (``lo[-1] = 0``). Unexposed faces get no element
        and the layers are counted from the exposed faces only, so that they do not overlap the
        tank's. A box on the tank's lattice (``lo`` a multiple of l0) has exactly the tank's
        lattice; otherwise its index boxes are shifted by less than l0/2 (``virtual_offset``)."""
        d = self.dim
        l0 = self.l0
        lo = np.asarray(lo, dtype=np.float64)
        if len(lo) != d or len(hi) != d or any(b <= a for a, b in zip(lo, hi)):
            raise ValueError(f"obstacle box {list(lo)}..{list(hi)} is empty")
        n = [cells(b - a, l0) for a, b in zip(lo, hi)]
        lo_i = [int(round(v / l0)) for v in lo]
        hi_i = [a + m - 1 for a, m in zip(lo_i, n)]
        offset = lo - np.asarray(lo_i) * l0
        offset[np.abs(offset) < 1e-9 * l0] = 0.0
        if exposed is None:
            exposed = [(True, True)] * (d - 1) + [(lo_i[-1] != 0 or offset[-1] != 0.0, True)]
        skip = tuple("xyz"[k] + side for k in range(d) for side, e in zip("-+", exposed[k]) if not e)
        self.elements.extend(_box_faces(offset + np.asarray(lo_i) * l0, offset + (np.asarray(hi_i) + 1) * l0,
                                        outward=True, skip=skip))

        def shrunk(layer):  # cells at depth > layer from the exposed faces
            a = [lo_i[k] + (layer if exposed[k][0] else 0) for k in range(d)]
            b = [hi_i[k] - (layer if exposed[k][1] else 0) for k in range(d)]
            return a, b

        ring = box_difference(shrunk(0), shrunk(1))
        pts = [self._points(b, offset) for b in ring]
        self.first_layer.append(np.concatenate(pts) if pts else np.zeros((0, d)))
        self._add_shells(shrunk, wall_layers, total_layers, grow=False, offset=offset)

    def _add_shells(self, box_at, wall_layers, total_layers, grow, offset=None):
        """Virtual boxes of layers 2..wall_layers (all terms) and wall_layers+1..total_layers
        (density only); ``box_at(L)`` is the index box bounded by layer L (outer for a tank)."""
        off = np.zeros(self.dim) if offset is None else np.asarray(offset, dtype=np.float64)
        for first, last, dens_only in ((2, wall_layers, False), (max(2, wall_layers + 1), total_layers, True)):
            if last < first:
                continue
            if grow:
                pieces = box_difference(box_at(last), box_at(first - 1))
            else:
                pieces = box_difference(box_at(first - 1), box_at(last))
            for lo, hi in pieces:
                if all(a <= b for a, b in zip(lo, hi)):
                    self.virtual.append((lo, hi, dens_only))
                    self.virtual_offset.append(off)

    def _points(self, box, offset=None) -> np.ndarray:
        lo, hi = box
        if any(a > b for a, b in zip(lo, hi)):
            return np.zeros((0, self.dim))
        off = np.zeros(self.dim) if offset is None else offset
        axes = [off[k] + (np.arange(a, b + 1) + 0.5) * self.l0 for k, (a, b) in enumerate(zip(lo, hi))]
        g = np.meshgrid(*axes, indexing="ij")
        return np.stack([v.ravel() for v in g], axis=1)

    # -- arrays for the compiled kernels ----------------------------------------------------------
    def wall_particles(self) -> np.ndarray:
        return np.concatenate(self.first_layer) if self.first_layer else np.zeros((0, self.dim))

    def virtual_points(self, density_only: bool | None = None) -> np.ndarray:
        """All virtual lattice points (tests, ``emps wallfit``); ``density_only`` filters by flag."""
        pts = [self._points((lo, hi), o) for (lo, hi, f), o in zip(self.virtual, self.virtual_offset)
               if density_only is None or f == density_only]
        return np.concatenate(pts) if pts else np.zeros((0, self.dim))

    def box_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(faces ``[n, 2, d]`` m, density-only flags ``[n]`` int64)."""
        faces = np.zeros((len(self.virtual), 2, self.dim))
        for b, ((lo, hi, _), o) in enumerate(zip(self.virtual, self.virtual_offset)):
            faces[b] = index_boxes_to_faces([(lo, hi)], self.l0, o)[0]
        return np.ascontiguousarray(faces), np.array([int(f) for _, _, f in self.virtual], dtype=np.int64)

    def element_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(planes ``[ne, d + 1]`` (n, o), edges ``[ne, m, d + 1]`` (e, c), edge counts ``[ne]``)."""
        d = self.dim
        ne = len(self.elements)
        m = max((len(e.edges) for e in self.elements), default=1)
        planes = np.zeros((ne, d + 1))
        edges = np.zeros((ne, m, d + 1))
        counts = np.zeros(ne, np.int64)
        for a, el in enumerate(self.elements):
            planes[a, :d], planes[a, d] = el.normal, el.offset
            counts[a] = len(el.edges)
            for j, (e, c) in enumerate(el.edges):
                edges[a, j, :d], edges[a, j, d] = e, c
        return planes, edges, counts

    def distances(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed plane distances ``[k, ne]`` (m) and facing flags ``[k, ne]`` of points ``x`` (numpy)."""
        planes, edges, counts = self.element_arrays()
        d = self.dim
        s = x @ planes[:, :d].T - planes[:, d]
        facing = np.ones_like(s, dtype=bool)
        for a in range(len(planes)):
            for j in range(counts[a]):
                facing[:, a] &= x @ edges[a, j, :d] >= edges[a, j, d] - 1e-12
        return s, facing
