"""The geometry of a pair, shared by the passes, the neighbour search, the wall models and the
probes: the offset of a neighbour, the masked weight of a pair, and the weighted sums of the
offsets (the free surface's auxiliary vector, the shift's concentration gradient).

``D`` is the dimension as a compile-time constant at every call site, so the 3D branch costs
nothing in 2D; inlined at the Numba level, the helpers compile under the caller's flags.
``X`` ``[D, n]`` positions (m), ``U`` ``[D, n]`` velocities (m/s), ``P`` ``[n]`` pressures (Pa).
"""

from __future__ import annotations

import math

from numba import njit

from emps.physics.kernel import in_support, weight

KW = dict(cache=True, fastmath={"reassoc", "nsz", "contract"}, error_model="numpy")


@njit(inline="always", cache=True)
def offset(D, X, j, x0, x1, x2):
    """(x_j - x_i) by components (m) and its squared length (m^2), for x_i = (x0, x1, x2); the
    third component is 0 in 2D."""
    d0 = X[0, j] - x0
    d1 = X[1, j] - x1
    if D > 2:
        d2 = X[2, j] - x2
        return d0, d1, d2, d0 * d0 + d1 * d1 + d2 * d2
    return d0, d1, 0.0, d0 * d0 + d1 * d1


@njit(inline="always", cache=True)
def masked_pair(D, X, j, x0, x1, x2, re, re2):
    """``offset`` of j from x_i = (x0, x1, x2), then 1/r (1/m) and w(r) masked to the support of
    ``re`` (``re2`` = re^2): (d0, d1, d2, r^2, 1/r, w)."""
    d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
    inv_r = math.sqrt(1.0 / r2)
    w = weight(inv_r, re)
    return d0, d1, d2, r2, inv_r, (w if in_support(r2, re2) else 0.0)


@njit(inline="always", **KW)
def offset_sums(D, i, X, nbr, a, b, re, re2, power):
    """(n*_i = sum w, and sum_j (x_j - x_i) w / r^power by component) over ``nbr[a:b]`` within
    ``re``, power 1 or 2: with power 1 minus the auxiliary sum of the ``asymmetry`` test (for a
    particle whose n* is already known to be low: its squared length is ``density_terms_row``'s
    third value), with power 2 the unscaled concentration gradient (1/m) of the Fickian shift,
    -A l0^2 (2d/n0) times it (``shift`` pass)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    s = 0.0
    g0 = g1 = g2 = 0.0
    for q in range(a, b):
        d0, d1, d2, r2, inv_r, w = masked_pair(D, X, nbr[q], x0, x1, x2, re, re2)
        s += w
        k = w * inv_r
        if power == 2:
            k *= inv_r
        g0 += k * d0
        g1 += k * d1
        if D > 2:
            g2 += k * d2
    return s, g0, g1, g2
