"""Discrete E-MPS operators over Verlet lists (compiled, parallel over particles, gather-style).

Each kernel loops over particles ``i`` in parallel, sums over the neighbours ``j`` of ``i`` in
list order and writes only row ``i`` of its output, so results are bit-identical on any number
of threads. Pair terms are small inlined functions; ``x_ij = x_j - x_i``, ``r = |x_ij|``.

Shapes: ``x``, ``u``: ``[n, d]``; ``kind``, ``p``, ``n``: ``[n]``; lists as in ``neighbours``.
"""

from __future__ import annotations

import math

from numba import njit, prange

from .kernel import weight
from .particles import FLUID, OUT, WALL

GRADIENT_MODELS = {"sum": 0, "min": 1, "cmps": 2}
LAPLACIAN_MODELS = {"standard": 0, "higher-order": 1}
GRAD_SUM, GRAD_MIN, GRAD_CMPS = 0, 1, 2
LAP_STANDARD, LAP_HIGHER = 0, 1


@njit(inline="always", cache=True)
def dist2(x, i, j):
    s = 0.0
    for k in range(x.shape[1]):
        dx = x[j, k] - x[i, k]
        s += dx * dx
    return s


@njit(inline="always", cache=True)
def carries_pressure(kind_j):
    return kind_j == FLUID or kind_j == WALL


@njit(inline="always", cache=True)
def gradient_pair(model, p_i, p_j, pmin_i, pmin_j):
    """Scalar factor of the pair term of eq 7 (``sum``), the classic ``min`` form, or eq 13."""
    if model == GRAD_SUM:
        return p_i + p_j
    if model == GRAD_MIN:
        return p_j - pmin_i
    return (p_i + p_j) - (pmin_i + pmin_j)


def laplacian_coefficient(model: int, constants, d: int, l0: float) -> float:
    """The factor in front of the Laplacian's sum (1/m^2 times the sum's own units): eq 8,
    2d / (n0 lambda0) with lambda0 in m^2 (the weight w is dimensionless); the higher-order model,
    2d / sum_lattice(re/r), dimensionless, since its weight re / r^3 already carries 1/m^2.
    ``constants``: ``kernel.LatticeConstants`` (lattice sums in units of l0)."""
    if model == LAP_STANDARD:
        return 2 * d / (constants.n0 * constants.lambda0 * l0 * l0)
    return 2 * d / constants.inv_r_sum


@njit(inline="always", cache=True)
def laplacian_pair(model, r, re):
    """Weight of ``(phi_j - phi_i)`` in eq 8 (``w(r)``) or eq 17 (``re / r^3``)."""
    if model == LAP_STANDARD:
        return weight(r, re)
    if r < re and r > 0.0:
        return re / (r * r * r)
    return 0.0


@njit(parallel=True, cache=True)
def number_density(x, kind, nbr_off, nbr, re, n_rows, out):
    """Particle number density (eq 5), ``n_i = sum_j w(r_ij)`` over all non-OUT neighbours."""
    re2 = re * re
    for i in prange(n_rows):
        s = 0.0
        if kind[i] != OUT:
            for q in range(nbr_off[i], nbr_off[i + 1]):
                j = nbr[q]
                if kind[j] == OUT:
                    continue
                r2 = dist2(x, i, j)
                if r2 < re2:
                    s += weight(math.sqrt(r2), re)
        out[i] = s


@njit(parallel=True, cache=True)
def minimum_pressure(x, kind, p, nbr_off, nbr, re, out):
    """``out[i] = min(P_i, min_j P_j)`` over pressure-carrying neighbours within ``re``."""
    re2 = re * re
    for i in prange(nbr_off.shape[0] - 1):
        m = p[i]
        for q in range(nbr_off[i], nbr_off[i + 1]):
            j = nbr[q]
            if carries_pressure(kind[j]) and dist2(x, i, j) < re2 and p[j] < m:
                m = p[j]
        out[i] = m


@njit(parallel=True, cache=True)
def pressure_gradient(x, kind, p, pmin, nbr_off, nbr, re, coef, model, n_rows, out):
    """Pressure gradient (Pa/m) of fluid particles ``i < n_rows``:
    ``coef * sum_j f_ij x_ij w(r_ij) / r_ij^2`` with ``coef = d / n0`` and ``f_ij`` from
    ``gradient_pair`` (eq 7, min, eq 13)."""
    d = x.shape[1]
    re2 = re * re
    for i in prange(n_rows):
        for k in range(d):
            out[i, k] = 0.0
        if kind[i] != FLUID:
            continue
        for q in range(nbr_off[i], nbr_off[i + 1]):
            j = nbr[q]
            if not carries_pressure(kind[j]):
                continue
            r2 = dist2(x, i, j)
            if r2 >= re2 or r2 == 0.0:
                continue
            f = gradient_pair(model, p[i], p[j], pmin[i], pmin[j]) * weight(math.sqrt(r2), re) / r2
            for k in range(d):
                out[i, k] += f * (x[j, k] - x[i, k])
        for k in range(d):
            out[i, k] *= coef


@njit(parallel=True, cache=True)
def laplacian(x, kind, u, nbr_off, nbr, re, coef, model, n_rows, out):
    """Laplacian of the vector field u (1/s per m ... units of u / m^2) for fluid ``i < n_rows``:
    ``coef * sum_j (u_j - u_i) g(r_ij)``, ``g`` from ``laplacian_pair``; walls count with their
    own (zero) velocity, dummy particles do not count."""
    d = x.shape[1]
    re2 = re * re
    for i in prange(n_rows):
        for k in range(d):
            out[i, k] = 0.0
        if kind[i] != FLUID:
            continue
        for q in range(nbr_off[i], nbr_off[i + 1]):
            j = nbr[q]
            if not carries_pressure(kind[j]):
                continue
            r2 = dist2(x, i, j)
            if r2 >= re2:
                continue
            g = laplacian_pair(model, math.sqrt(r2), re)
            for k in range(d):
                out[i, k] += g * (u[j, k] - u[i, k])
        for k in range(d):
            out[i, k] *= coef


@njit(parallel=True, cache=True)
def collision(x, u, kind, nbr_off, nbr, dist, restitution, n_rows, u_out):
    """Too-close particle treatment of explicit MPS codes: every approaching pair closer than
    ``dist`` (m) exchanges ``(1 + e)/2`` of its normal relative velocity (equal masses), or reflects
    ``(1 + e)`` of it against a fixed wall or dummy particle. Jacobi-style: reads ``u``, writes ``u_out``."""
    d = x.shape[1]
    d2 = dist * dist
    for i in prange(n_rows):
        for k in range(d):
            u_out[i, k] = u[i, k]
        if kind[i] != FLUID:
            continue
        for q in range(nbr_off[i], nbr_off[i + 1]):
            j = nbr[q]
            if kind[j] == OUT:
                continue
            r2 = dist2(x, i, j)
            if r2 >= d2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            vn = 0.0
            for k in range(d):
                vn += (u[i, k] - u[j, k]) * (x[j, k] - x[i, k])
            vn /= r
            if vn > 0.0:
                share = 0.5 if kind[j] == FLUID else 1.0
                for k in range(d):
                    u_out[i, k] -= (1.0 + restitution) * share * vn * (x[j, k] - x[i, k]) / r


FROM_FLUID, FROM_WALL, FROM_CARRIERS = 0, 1, 2  # whose pressures ``carried_sums`` averages


@njit(inline="always", cache=True)
def carried_sums(x, kind, p, nbr_off, nbr, i, re, rho, g, floor, source):
    """(sum_j w_ij, sum_j w_ij (P_j - rho g . (x_j - x_i))) over the neighbours j of i within
    ``re`` that are fluid, wall, or either (``source``: ``FROM_FLUID``, ``FROM_WALL``,
    ``FROM_CARRIERS``), distances floored at ``floor`` (m)."""
    d = x.shape[1]
    re2 = re * re
    sw = 0.0
    sp = 0.0
    for q in range(nbr_off[i], nbr_off[i + 1]):
        j = nbr[q]
        if source == FROM_FLUID:
            if kind[j] != FLUID:
                continue
        elif source == FROM_WALL:
            if kind[j] != WALL:
                continue
        elif not carries_pressure(kind[j]):
            continue
        r2 = dist2(x, i, j)
        if r2 >= re2:
            continue
        w = weight(max(math.sqrt(r2), floor), re)
        h = 0.0
        for k in range(d):
            h += g[k] * (x[j, k] - x[i, k])
        sw += w
        sp += w * (p[j] - rho * h)
    return sw, sp


@njit(parallel=True, cache=True)
def wall_pressure(x, kind, p, nbr_off, nbr, re, rho, g, floor, first, last):
    """Pressure (Pa) of wall particles ``first <= i < last`` from the fluid around them: the
    kernel average ``sum_j w_ij (P_j - rho g . (x_j - x_i)) / sum_j w_ij`` over fluid ``j`` within
    ``re`` (the report: wall pressures "calculated by summation of fluid particles in their
    neighbourhoods"), with the hydrostatic correction; distances floored at ``floor`` (m);
    0 when no fluid is near, and never negative."""
    for i in prange(first, last):
        sw, sp = carried_sums(x, kind, p, nbr_off, nbr, i, re, rho, g, floor, FROM_FLUID)
        v = sp / sw if sw > 0.0 else 0.0
        p[i] = v if v > 0.0 else 0.0


@njit(parallel=True, cache=True)
def smooth_pressure(x, kind, p, nbr_off, nbr, re, rho, g, floor, nf, alpha, buf):
    """Pressure smoothing (``pressure.smoothing = alpha``, docs/method.md): each fluid particle's
    pressure becomes ``(1 - alpha) P_i + alpha P~_i``, with ``P~_i`` the kernel average of the
    pressure carriers around it (fluid and wall, not i itself) carried to x_i by the hydrostatic
    correction, as for a wall particle (``wall_pressure``); a particle with no carrier within
    ``re`` keeps its pressure. All averages are taken from the unsmoothed pressures (``buf``
    holds the new fluid values until every row is done), so a hydrostatic field is left as it is."""
    for i in prange(nf):
        if kind[i] != FLUID:
            buf[i] = p[i]
            continue
        sw, sp = carried_sums(x, kind, p, nbr_off, nbr, i, re, rho, g, floor, FROM_CARRIERS)
        if sw > 0.0:
            v = sp / sw
            buf[i] = (1.0 - alpha) * p[i] + alpha * (v if v > 0.0 else 0.0)
        else:
            buf[i] = p[i]
    for i in prange(nf):
        p[i] = buf[i]
