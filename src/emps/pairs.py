"""Inlined pair helpers shared by the fast engine's passes (``engine``), its list build
(``celllists``) and the wall models' engine terms (``walls.terms``).

``D`` is the dimension as a compile-time constant at every call site, so the 3D branch costs
nothing in 2D; inlined at the Numba level, the helpers compile under the caller's flags.
"""

from __future__ import annotations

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
