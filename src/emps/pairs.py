"""Inlined pair helpers shared by the fast engine's passes (``engine``), its list build
(``celllists``), the wall models' engine terms (``walls.terms``) and the probes' cluster search
(``probes``): the pair offset, and the kernel average of pressures carried hydrostatically to a
particle.

``D`` is the dimension as a compile-time constant at every call site, so the 3D branch costs
nothing in 2D; inlined at the Numba level, the helpers compile under the caller's flags.
"""

from __future__ import annotations

import math

from numba import njit


@njit(inline="always", cache=True)
def offset(D, X, j, x0, x1, x2):
    """(x_j - x_i) by components and its squared length, for ``X`` ``[d, n]`` and x_i =
    (x0, x1, x2); the third component is 0 in 2D."""
    d0 = X[0, j] - x0
    d1 = X[1, j] - x1
    if D > 2:
        d2 = X[2, j] - x2
        return d0, d1, d2, d0 * d0 + d1 * d1 + d2 * d2
    return d0, d1, 0.0, d0 * d0 + d1 * d1


@njit(inline="always", cache=True)
def carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor):
    """(sum_j w, sum_j w (P_j - rho g . (x_j - x_i))) over the list entries ``nbr[a:b]`` within
    ``re`` (``re2`` = re^2), distances floored at ``floor``: the kernel average of the pressures
    carried to x_i by the hydrostatic correction (wall pressures, pressure smoothing, the one-layer
    wall's P~)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    sw = 0.0
    sp = 0.0
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        h = g0 * d0 + g1 * d1
        if D > 2:
            h += g2 * d2
        w = re / max(math.sqrt(r2), floor) - 1.0
        w = w if r2 < re2 else 0.0
        sw += w
        sp += w * (P[j] - rho * h)
    return sw, sp
