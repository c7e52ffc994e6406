"""Exact sums over the virtual lattice of removed wall layers, by orthant tables.

The one-layer wall keeps only the first layer of wall particles; the deeper layers of the
multi-layer wall (the "virtual lattice") are not stored. Their effect on a fluid particle at
``x`` is a sum over the virtual points ``v`` of a pair function of ``x_iv = x_v - x``:

- ``Z_n(x) = sum_v w(r; re_n)``, the number density of the removed layers (eq 19-21);
- ``Z_l(x) = sum_v g(r; re_lap)``, the Laplacian weight of eq 26 (``g = w`` for eq 8, ``re/r^3`` for
  eq 17);
- ``G(x) = sum_v x_iv w(r; re_grad) / r^2`` (vector, m^-1) and
  ``M(x) = sum_v x_iv x_iv^T w(r; re_grad) / r^2`` (symmetric matrix, dimensionless), from which
  the pressure-gradient term of pressure points whose pressure varies linearly follows exactly
  (``walls.one_layer``).

The virtual lattice of an axis-aligned wall on the particle lattice is a union of disjoint boxes
of lattice points (``box_difference``). The sum over one box is, by inclusion-exclusion along
each axis, a signed sum of ``2^d`` sums over *orthants* (all lattice points ``c + (m + 1/2) l0``
with every ``m_k >= 0``), and the orthant sum is a function of ``y = (x - c) / l0`` only. That
function is tabulated once per run (``orthant_table``, cached per radii and dimension) on a grid
of spacing ``l0 / N`` whose nodes include every lattice position, so that:

- it is zero for ``y_k < 1/2 - re/l0`` in any axis (every orthant point is farther than re);
- it is periodic with period 1 in ``y_k`` for ``y_k >= re/l0 - 1/2`` (the points with
  ``m_k < 0`` that the orthant lacks are all out of reach), so the table stops one period later;
- interpolation (multilinear) is linear in the node values, so the interpolated box sum is the
  sum over the box's points of the interpolant of each point's pair function: exact at lattice
  positions (to rounding), and off the lattice within the interpolation error of pair functions
  of points at least 1.5 l0 away (measured in ``tests/walls/test_one_layer.py``).

Shapes: a table is ``[n^d, n_comp]`` (node index ``(i0 n + i1) n + i2``), with components
``COMP_DENSITY``, ``COMP_LAPLACIAN``, then ``G`` (d), then ``M`` (d(d+1)/2, upper triangle row by
row). Boxes are ``[n_box, 2, d]``: lower and upper cell faces (m) of the box's lattice cells.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange

from emps.physics.kernel import weight
from emps.physics.operators import laplacian_weight

COMP_DENSITY, COMP_LAPLACIAN, COMP_G = 0, 1, 2
#: table geometry ``tab`` (in units of l0): y0, h, n (nodes per axis), y_per, re_max, n_per_l0
TAB_Y0, TAB_H, TAB_N, TAB_YPER, TAB_REMAX, TAB_NPL = range(6)


def n_components(dim: int) -> int:
    return 2 + dim + dim * (dim + 1) // 2


def default_nodes_per_l0(dim: int) -> int:
    """Table nodes per l0: 32 in 2D (2.4 MB at re = 3.5 l0), 8 in 3D (24 MB)."""
    return 32 if dim == 2 else 8


@njit(parallel=True, cache=True)
def _fill_table(dim, n, y0, h, re_n, re_l, re_g, lap_model, mmax, table):
    """Every node of the orthant table: the sums of the pair functions over the orthant's lattice
    points within reach (``table[node, comp]``, units of l0), one node per parallel iteration."""
    re_max = max(re_n, max(re_l, re_g))
    ncomp = table.shape[1]
    total = n**dim
    for node in prange(total):
        y = np.zeros(3)
        stride = 1
        for k in range(dim - 1, -1, -1):
            y[k] = y0 + ((node // stride) % n) * h
            stride *= n
        acc = np.zeros(ncomp)
        rel = np.zeros(3)
        m2 = mmax if dim == 3 else 1
        for a in range(mmax):
            rel[0] = a + 0.5 - y[0]
            if abs(rel[0]) >= re_max:
                continue
            for b in range(mmax):
                rel[1] = b + 0.5 - y[1]
                if abs(rel[1]) >= re_max:
                    continue
                for c in range(m2):
                    if dim == 3:
                        rel[2] = c + 0.5 - y[2]
                    r2 = 0.0
                    for k in range(dim):
                        r2 += rel[k] * rel[k]
                    if r2 == 0.0:
                        continue
                    r = math.sqrt(r2)
                    if r < re_n:
                        acc[COMP_DENSITY] += weight(1.0 / r, re_n)
                    if r < re_l:
                        acc[COMP_LAPLACIAN] += laplacian_weight(lap_model, r2, re_l)
                    if r < re_g:
                        f = weight(1.0 / r, re_g) / r2
                        q = COMP_G + dim
                        for k in range(dim):
                            acc[COMP_G + k] += f * rel[k]
                            for m in range(k, dim):
                                acc[q] += f * rel[k] * rel[m]
                                q += 1
        for c in range(ncomp):
            table[node, c] = acc[c]


@lru_cache(maxsize=8)
def orthant_table(dim: int, re_n: float, re_l: float, re_g: float, lap_model: int, nodes_per_l0: int):
    """Tabulated orthant sums (l0 = 1; radii in l0). Returns ``(table, tab)``; cached per arguments.

    Units (multiply by the physical factor when l0 != 1): density dimensionless; Laplacian
    dimensionless for eq 8, 1/l0^2 for eq 17; G 1/l0; M dimensionless."""
    re_max = max(re_n, re_l, re_g)
    h = 1.0 / nodes_per_l0
    y0 = 0.5 - math.ceil(re_max)  # a lattice position, below 1/2 - re_max
    y_per = y0 + math.ceil(re_max - 0.5 - y0)  # first lattice position >= re_max - 1/2
    n = int(round((y_per + 1.0 - y0) / h)) + 1
    # orthant points (m + 1/2) within re_max of some node: m < y_per + 1 + re_max
    mmax = int(math.ceil(y_per + 1.0 + re_max)) + 1
    table = np.zeros((n**dim, n_components(dim)))
    _fill_table(dim, n, y0, h, re_n, re_l, re_g, lap_model, mmax, table)
    tab = np.array([y0, h, float(n), y_per, re_max, float(nodes_per_l0)])
    return table, tab


def box_difference(outer, inner) -> list[tuple[list[int], list[int]]]:
    """Disjoint index boxes covering ``outer \\ inner`` (inclusive integer bounds ``(lo, hi)``);
    ``inner`` may stick out of ``outer`` or be empty."""
    lo, hi = list(outer[0]), list(outer[1])
    ilo, ihi = list(inner[0]), list(inner[1])
    d = len(lo)
    if any(ilo[k] > ihi[k] or ihi[k] < lo[k] or ilo[k] > hi[k] for k in range(d)):
        return [(lo, hi)]
    out = []
    for k in range(d):
        if ilo[k] > lo[k]:
            blo, bhi = list(lo), list(hi)
            bhi[k] = ilo[k] - 1
            out.append((blo, bhi))
            lo[k] = ilo[k]
        if ihi[k] < hi[k]:
            blo, bhi = list(lo), list(hi)
            blo[k] = ihi[k] + 1
            out.append((blo, bhi))
            hi[k] = ihi[k]
    return out


def index_boxes_to_faces(boxes, l0: float, origin=None) -> np.ndarray:
    """Index boxes (lattice points at ``origin + (i + 1/2) l0``) as cell faces ``[n, 2, d]`` in m."""
    if not boxes:
        return np.zeros((0, 2, len(origin) if origin is not None else 2))
    d = len(boxes[0][0])
    o = np.zeros(d) if origin is None else np.asarray(origin, dtype=np.float64)
    out = np.empty((len(boxes), 2, d))
    for b, (lo, hi) in enumerate(boxes):
        out[b, 0] = o + np.asarray(lo) * l0
        out[b, 1] = o + (np.asarray(hi) + 1) * l0
    return out
