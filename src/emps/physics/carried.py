"""Pressures carried hydrostatically to a point: the kernel average over neighbours j of
``P_j - rho g . (x_j - x_i)``, the pressure of a wall particle (multi-layer wall), of a one-layer
wall's pressure points (P~) and the pressure smoothing (``pressure.smoothing``).

``D`` is the dimension as a compile-time constant; ``X`` ``[D, n]`` positions (m), ``P`` ``[n]``
pressures (Pa); the neighbours ``nbr[a:b]`` (``emps.neighbours``).
"""

from __future__ import annotations

import math

from numba import njit

from emps.physics.kernel import weight
from emps.physics.pairs import offset


@njit(inline="always", cache=True)
def carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor):
    """(sum_j w, sum_j w (P_j - rho g . (x_j - x_i))) over ``nbr[a:b]`` within ``re`` (``re2`` =
    re^2), distances floored at ``floor`` (m): the kernel average of the pressures carried to x_i by
    the hydrostatic correction (wall pressures, pressure smoothing, the one-layer wall's P~).
    rho in kg/m^3, g in m/s^2; the second sum in Pa."""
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
        w = weight(1.0 / max(math.sqrt(r2), floor), re)  # the distance floored (never 1/0)
        w = w if r2 < re2 else 0.0
        sw += w
        sp += w * (P[j] - rho * h)
    return sw, sp


@njit(inline="always", cache=True)
def carried_average(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor):
    """The carried pressures' kernel average at x_i (Pa), clipped at 0; 0 with no carrier in reach
    (``carried_sums``): the pressure of a wall particle."""
    sw, sp = carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor)
    v = sp / sw if sw > 0.0 else 0.0
    return v if v > 0.0 else 0.0


@njit(inline="always", cache=True)
def smoothed_pressure(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor, alpha):
    """``(1 - alpha) P_i + alpha <P>_i`` (Pa), ``<P>_i`` the carried average of the neighbours
    (clipped at 0); P_i unchanged with no neighbour in reach (``pressure.smoothing`` = alpha)."""
    sw, sp = carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor)
    if sw > 0.0:
        v = sp / sw
        return (1.0 - alpha) * P[i] + alpha * (v if v > 0.0 else 0.0)
    return P[i]
