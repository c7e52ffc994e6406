"""Case geometry on the particle lattice: fluid blocks and the tank.

The tank's inner region is ``[0, L_1] x ... x [0, L_d]`` (m); the last axis is vertical and the
tank is open at the top. Particles sit at ``(i + 1/2) l0`` so the first fluid layer is ``l0/2``
from a wall line and the first wall layer ``l0/2`` behind it: fluid and wall form one lattice.
Sizes are re-meshed at the case's ``l0`` by rounding to whole particle counts.
"""

from __future__ import annotations

import itertools

import numpy as np


def cells(length: float, l0: float) -> int:
    """Number of lattice cells of size l0 in a length (m), at least 1."""
    return max(1, int(round(length / l0)))


def block_particles(lo, hi, l0: float) -> np.ndarray:
    """Lattice points ``lo + (i + 1/2) l0`` filling the box ``[lo, hi]`` (m), shape ``[n, d]``."""
    axes = [lo_k + (np.arange(cells(hi_k - lo_k, l0)) + 0.5) * l0 for lo_k, hi_k in zip(lo, hi)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def fluid_particles(case) -> np.ndarray:
    """Fluid lattice points of the case's blocks, on the tank's lattice, outside every obstacle.

    A block's ends are rounded to the nearest tank lattice lines (``round(min / l0)``,
    ``round(max / l0)``; a block starting at 0 fills ``cells(max, l0)`` cells as before) and
    clipped to the tank as re-meshed, so that fluid never overlaps the tank's wall particles
    when the tank's size is not a multiple of l0 (a column at the far end of the MARIN tank)."""
    from emps.walls.obstacles import obstacle_boxes, outside_obstacles

    l0 = case.resolution.l0
    n_tank = [cells(t, l0) for t in case.geometry.tank]
    blocks = []
    for b in case.geometry.fluid:
        i0 = [min(max(0, int(round(v / l0))), n - 1) for v, n in zip(b.min, n_tank)]
        i1 = [min(max(a + 1, int(round(v / l0))), n) for a, v, n in zip(i0, b.max, n_tank)]
        blocks.append(block_particles(np.asarray(i0) * l0, np.asarray(i1) * l0, l0))
    x = np.concatenate(blocks)
    x = x[outside_obstacles(x, obstacle_boxes(case), l0)]
    if len(x) == 0:
        from emps.case.schema import CaseError

        raise CaseError("key 'geometry.fluid': every fluid particle lies inside an obstacle (geometry.obstacles)")
    # blocks that touch or overlap must not duplicate particles
    key = np.round(x / l0 * 2).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return x[np.sort(first)]


def tank_shell(tank, l0: float, layers: int) -> tuple[np.ndarray, np.ndarray]:
    """Lattice points of the tank walls, ``layers`` deep, on every side but the top.

    Returns ``(points [m, d], layer [m])`` where ``layer`` is 1 for the layer next to the fluid,
    2 behind it, and so on (Chebyshev distance, so corners are filled)."""
    d = len(tank)
    n_in = [cells(t, l0) for t in tank]
    ranges = [range(-layers, n + layers) for n in n_in[:-1]] + [range(-layers, n_in[-1])]
    idx = np.array(list(itertools.product(*ranges)), dtype=np.int64).reshape(-1, d)
    below = np.maximum(-idx, 0)
    above = np.maximum(idx - (np.array(n_in) - 1), 0)
    above[:, -1] = 0  # open top
    layer = np.maximum(below, above).max(axis=1)
    sel = layer > 0
    return (idx[sel] + 0.5) * l0, layer[sel]


def domain_bounds(tank, l0: float, layers: int) -> tuple[np.ndarray, np.ndarray]:
    """Box outside which a fluid particle counts as having left the domain (m).

    The tank with its wall layers; vertically up to twice the tank height (splashes may rise above
    the walls and fall back)."""
    t = np.asarray(tank, dtype=np.float64)
    lo = -np.full(len(t), layers * l0)
    hi = t + layers * l0
    hi[-1] = 2.0 * t[-1]
    return lo, hi
