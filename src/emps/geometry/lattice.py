"""Case geometry on the particle lattice: fluid blocks and the tank.

The tank's inner region is ``[0, L_1] x ... x [0, L_d]`` (m); the last axis is vertical and the
tank is open at the top. Particles sit at ``(i + 1/2) l0`` so the first fluid layer is ``l0/2``
from a wall line and the first wall layer ``l0/2`` behind it: fluid and wall form one lattice.
Sizes are re-meshed at the case's ``l0`` by rounding to whole particle counts.
"""

from __future__ import annotations

import itertools
import math

import numpy as np


def cells(length: float, l0: float) -> int:
    """Number of lattice cells of size l0 in a length (m), at least 1."""
    return max(1, int(round(length / l0)))


def layers_needed(radius: float) -> int:
    """Lattice layers within a radius given in l0 (strictly closer than it)."""
    return max(1, math.ceil(radius - 1e-9) - 1)


def total_layers(case) -> int:
    """Wall + dummy layers of the multi-layer wall (``walls.multilayer``): those the largest radius
    needs, or ``wall.layers``."""
    k = case.kernel
    if case.wall.layers is not None:
        return case.wall.layers
    return layers_needed(max(k.radius_density, k.radius_gradient, k.radius_laplacian))


def block_particles(lo, hi, l0: float) -> np.ndarray:
    """Lattice points ``lo + (i + 1/2) l0`` filling the box ``[lo, hi]`` (m), shape ``[n, d]``."""
    axes = [lo_k + (np.arange(cells(hi_k - lo_k, l0)) + 0.5) * l0 for lo_k, hi_k in zip(lo, hi)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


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
