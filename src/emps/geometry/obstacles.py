"""Box obstacles inside the tank (``geometry.obstacles``), for both wall models.

An obstacle is a solid axis-aligned box ``[min, max]`` (m) inside the tank. It is re-meshed at l0
on its *own* lattice, like a fluid block: its cells are ``min + (i + 1/2) l0`` with a whole number
of cells per axis (``geometry.cells``), so its faces stay where the case puts them (the MARIN box
at x = 0.66-0.82 m is not on the tank's lattice at l0 = 0.04 m) and only its size is rounded.

A face that lies on a tank wall (a box standing on the floor, or against a side wall) is not
exposed: it gets no wall particles and the layers are counted from the other faces only, so that
they do not overlap the tank's own layers. The depth of a cell is its Chebyshev distance, in
cells, to the nearest exposed face (1 for the cells next to the fluid); corners and edges are
filled, as the tank's corners are (``geometry.tank_shell``).

- multi-layer wall (``walls.multilayer``): cells of depth ``<= wall_layers`` are WALL particles,
  deeper ones up to ``total_layers`` DUMMY particles; deeper cells are out of every fluid
  particle's reach and are left out;
- one-layer wall (``walls.one_layer``): the depth-1 cells are its wall particles, depths
  ``2..total_layers`` the virtual lattice of the removed layers, the exposed faces its planar wall
  elements (``WallGeometry.add_box_obstacle``).

Fluid generation leaves out every lattice point closer than l0/2 to a box (``outside_obstacles``):
a fluid block may overlap an obstacle, the box simply displaces that water.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emps.geometry.lattice import cells

_TOL = 1e-9


@dataclass(frozen=True)
class Box:
    lo: np.ndarray  #: m, lower corner as re-meshed
    l0: float  #: m, the lattice spacing
    hi: np.ndarray  #: m, upper corner as re-meshed (lo + n l0)
    n: tuple  #: cells per axis
    exposed: tuple  #: ((lower face exposed, upper face exposed) per axis)


def remeshed_tank(tank, l0: float) -> np.ndarray:
    """The tank's inner size as re-meshed at l0 (m)."""
    return np.array([cells(t, l0) * l0 for t in tank])


def obstacle_boxes(case) -> list[Box]:
    """The case's obstacles re-meshed at its l0, with the faces that touch a tank wall marked."""
    l0 = case.resolution.l0
    size = remeshed_tank(case.geometry.tank, l0)
    out = []
    for ob in getattr(case.geometry, "obstacles", []) or []:
        lo = np.asarray(ob.min, dtype=np.float64)
        n = tuple(cells(b - a, l0) for a, b in zip(ob.min, ob.max))
        hi = lo + np.asarray(n) * l0
        tol = _TOL * max(1.0, float(size.max()))
        exposed = []
        for k in range(len(lo)):
            low = lo[k] > tol
            # the top of the tank is open: a box reaching it keeps its top face
            high = hi[k] < size[k] - tol or k == len(lo) - 1
            exposed.append((low, high))
        out.append(Box(lo, l0, hi, n, tuple(exposed)))
    return out


def cell_depths(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """(cell centres ``[m, d]`` m, Chebyshev depth ``[m]`` from the exposed faces) of a box."""
    idx = np.array(list(np.ndindex(*box.n)), dtype=np.int64).reshape(-1, len(box.n))
    big = np.iinfo(np.int64).max // 4
    depth = np.full(len(idx), big, dtype=np.int64)
    for k, (low, high) in enumerate(box.exposed):
        if low:
            depth = np.minimum(depth, idx[:, k] + 1)
        if high:
            depth = np.minimum(depth, box.n[k] - idx[:, k])
    return box.lo + (idx + 0.5) * box.l0, depth


def outside_obstacles(x: np.ndarray, boxes: list[Box], l0: float) -> np.ndarray:
    """Mask of the points ``x`` ``[n, d]`` at least l0/2 (to rounding) from every box."""
    keep = np.ones(len(x), dtype=bool)
    margin = 0.5 * l0 * (1.0 - 1e-6)
    for box in boxes:
        inside = np.all((x > box.lo - margin) & (x < box.hi + margin), axis=1)
        keep &= ~inside
    return keep
