"""The one-layer wall's terms in the step (eq 19-29): the only implementation of them.

The passes call them through ``emps.walls.hooks`` (code 1), after their own sums over the listed
neighbours of fluid particle ``i``; the model class (``walls.one_layer.model.OneLayerWall``) builds
their data. Per particle, from its position, without per-particle buffers:

- ``density``: the removed layers' number density Z_n (eq 19-21) at x* / x**, from the tabulated
  orthant sums (``walls.one_layer.tables``) or the report's fitted polynomials;
- ``laplacian``: eq 26 with a wall at rest, ``(0 - u_i) Z_l(x_i)``, unscaled, at x^k;
- ``gradient``: the removed layers as pressure points (eq 27-29), unscaled, at x**: in closed form
  from the tabulated moments G and M and the first-layer wall particles' pressures carried to
  x_i (``P~``), or point by point where some point's pressure would be negative;
- ``collision``: none;
- ``constrain``: ``f_imp`` (eq 27), after the position updates; with ``record`` it keeps the
  closest approach and the activations per particle (by original index).

Each term first looks up a coarse near-wall mask (``MASK_*``, built by the model at set-up) so
that particles away from the walls, most of them, skip it after one look-up.

The one-layer terms' inner functions (``_ol_*``) are ordinary compiled functions called from the
inlined terms, not inlined into the passes: that keeps the passes' compilation short, and
inlining their inner loops into a ``prange`` body with a reduction trips a numba bug
(numba/numba#10132, "unexpected cycle in lookup()").

Layout of ``wf`` ``[rows, n_comp]``: rows ``0..T-1`` the orthant table itself, then one row per
virtual box (lower then upper cell faces), one per element plane (n, o), one per element edge
(e, c; ``M`` rows per element), the table geometry ``tab``,
the polynomial coefficients (4 per row) and the closest-approach diagnostic (``n_comp`` per row,
by original particle index). ``wi``: row 0 the header ``H_*``; rows 1.. column 0 the density-only
flags of the boxes, column 1 the edge counts of the elements, columns 2-4 the polynomial
exponents; then the impermeability counts (``WI_W`` per row, by original index), then the
near-wall mask (``WI_W`` cells per row).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

from emps.physics.carried import carried_sums
from emps.physics.kernel import weight


class OneLayerParams(NamedTuple):
    """The one-layer wall's constants in the step, read by name (``wp``); its tables and geometry,
    variable-length data, are in the packed ``wf`` / ``wi``."""

    l0: float  #: m, particle spacing
    inv_l0: float  #: 1/m
    lap_scale: float  #: factor of the tabulated Laplacian weight (1, or 1/l0^2 for eq 17)
    density: float  #: kg/m^3
    re_gradient: float  #: m
    floor: float  #: m, distance floor of the carried pressures (0.5 l0)
    min_distance: float  #: m, d_min of f_imp
    restitution: float  #: of f_imp
    band: float  #: in l0, walls within this distance enter the polynomial density
    polynomial: float  #: 1 if the density uses the report's polynomials, 0 for the exact table
    g0: float  #: m/s^2, gravity by component
    g1: float
    g2: float
    reach: float  #: m, the tables' reach (re_max)
    mask_lo0: float  #: m, lower corner of the near-wall mask
    mask_lo1: float
    mask_lo2: float
    mask_inv: float  #: 1/m, inverse cell size of the mask

# wi header (row 0)
(H_NB, H_NE, H_M, H_NT, H_RBOX, H_RPLANE, H_REDGE, H_RTAB, H_RPOLY, H_RWMIN, H_RCONT, H_NC, H_RMASK, H_MD0, H_MD1,
 H_MD2) = range(16)
WI_W = 32  #: width of wi (header entries, and counts per row of the contacts block)
# bits of the near-wall mask (a coarse grid over the walls, built by the wall model at set-up)
MASK_ANY_BOX, MASK_PRESSURE_BOX, MASK_ELEMENT = 1, 2, 4
PER_ROW = 4
# table geometry (row H_RTAB), as ``walls.lattice`` ``tab``
T_Y0, T_H, T_N, T_YPER, T_REMAX, T_NPL = range(6)
C_DENS, C_LAP, C_G = 0, 1, 2

# the engine's flags (engine.FASTMATH): reassociation and contraction only, results depend on rounding only
KW = dict(cache=True, error_model="numpy", fastmath={"reassoc", "nsz", "contract"})


# -- accessors -----------------------------------------------------------------------------------
@njit(inline="always", **KW)
def _axis(yk, y0, y_per, npl, n):
    """Node index and fraction along one table axis ; -1 out of reach."""
    i = -1
    f = 0.0
    if yk >= y0:
        if yk >= y_per + 1.0:
            yk = y_per + ((yk - y_per) % 1.0)
        s = (yk - y0) * npl
        i = int(math.floor(s))
        if i >= n - 1:
            i = n - 2
        f = s - i
    return i, f


@njit(inline="always", **KW)
def _tval(D, wf, base, n, f0, f1, f2, c):
    """Multilinear interpolation of table component c in the cell at node ``base``."""
    if D == 2:
        return ((1.0 - f0) * (1.0 - f1) * wf[base, c] + (1.0 - f0) * f1 * wf[base + 1, c]
                + f0 * (1.0 - f1) * wf[base + n, c] + f0 * f1 * wf[base + n + 1, c])
    nn = n * n
    g0, g1, g2 = 1.0 - f0, 1.0 - f1, 1.0 - f2
    return (g0 * g1 * g2 * wf[base, c] + g0 * g1 * f2 * wf[base + 1, c]
            + g0 * f1 * g2 * wf[base + n, c] + g0 * f1 * f2 * wf[base + n + 1, c]
            + f0 * g1 * g2 * wf[base + nn, c] + f0 * g1 * f2 * wf[base + nn + 1, c]
            + f0 * f1 * g2 * wf[base + nn + n, c] + f0 * f1 * f2 * wf[base + nn + n + 1, c])


@njit(inline="always", **KW)
def _box_near(D, wf, r, x0, x1, x2, reach):
    """Is the point within ``reach`` (cube) of the virtual box in wf row r?"""
    near = (x0 >= wf[r, 0] - reach) & (x0 <= wf[r, D] + reach) & (x1 >= wf[r, 1] - reach) & (x1 <= wf[r, D + 1] + reach)
    if D > 2:
        near = near & (x2 >= wf[r, 2] - reach) & (x2 <= wf[r, 5] + reach)
    return near


@njit(inline="always", **KW)
def _table_geometry(wf, wi, wp):
    """(y0, y_per, nodes per l0, nodes per axis, 1/l0) of the orthant table."""
    rt = wi[0, H_RTAB]
    return wf[rt, T_Y0], wf[rt, T_YPER], wf[rt, T_NPL], int(wf[rt, T_N]), wp.inv_l0


@njit(inline="always", **KW)
def _axis_pair(xk, lo, hi, inv_l0, y0, y_per, npl, n):
    """Table index and fraction along one axis for the box's lower and upper face."""
    il, fl = _axis((xk - lo) * inv_l0, y0, y_per, npl, n)
    ih, fh = _axis((xk - hi) * inv_l0, y0, y_per, npl, n)
    return il, fl, ih, fh


@njit(inline="always", **KW)
def _box_axes(D, wf, r, x0, x1, x2, y0, y_per, npl, n, inv_l0):
    """Per-axis table positions of the point against the faces of the box in wf row r."""
    a = _axis_pair(x0, wf[r, 0], wf[r, D], inv_l0, y0, y_per, npl, n)
    b = _axis_pair(x1, wf[r, 1], wf[r, D + 1], inv_l0, y0, y_per, npl, n)
    c = (0, 0.0, 0, 0.0)
    if D > 2:
        c = _axis_pair(x2, wf[r, 2], wf[r, 5], inv_l0, y0, y_per, npl, n)
    return a, b, c


@njit(inline="always", **KW)
def _pick(D, s, a, b, c, n):
    """Orthant s (bit k: upper face along axis k) from ``_box_axes``: (valid, node, f0, f1, f2, sign)."""
    i0, f0 = (a[2], a[3]) if s & 1 else (a[0], a[1])
    i1, f1 = (b[2], b[3]) if (s >> 1) & 1 else (b[0], b[1])
    i2, f2 = 0, 0.0
    par = (s & 1) + ((s >> 1) & 1)
    if D > 2:
        i2, f2 = (c[2], c[3]) if (s >> 2) & 1 else (c[0], c[1])
        par += (s >> 2) & 1
    sign = -1.0 if par & 1 else 1.0
    base = (i0 * n + i1) * n + i2 if D > 2 else i0 * n + i1
    return (i0 >= 0) & (i1 >= 0) & (i2 >= 0), base, f0, f1, f2, sign


@njit(inline="always", **KW)
def _coords(D, i, X):
    """Position of particle i (m; the third is 0 in 2D)."""
    return X[0, i], X[1, i], (X[2, i] if D > 2 else 0.0)


@njit(inline="always", **KW)
def _element_distance(D, wf, wi, e, x0, x1, x2):
    """(signed plane distance, squared distance of the projection outside the edges) of the
    point to element e ."""
    rp = wi[0, H_RPLANE] + e
    s = -wf[rp, D] + wf[rp, 0] * x0 + wf[rp, 1] * x1
    if D > 2:
        s += wf[rp, 2] * x2
    out2 = 0.0
    r0 = wi[0, H_REDGE] + e * wi[0, H_M]
    for j in range(wi[1 + e, 1]):
        r = r0 + j
        v = wf[r, D] - wf[r, 0] * x0 - wf[r, 1] * x1
        if D > 2:
            v -= wf[r, 2] * x2
        if v > 0.0:
            out2 += v * v
    return s, out2


# -- one-layer wall ------------------------------------------------------------------------------
@njit(**KW)
def _poly_density(D, wf, wi, wp, x0, x1, x2):
    """Eq 19 / 21 (three walls in 3D): the fitted cubic of the sorted distances (in l0) to the
    walls within the band; 0 away from walls, never negative ."""
    l0 = wp.l0
    band = wp.band
    s0 = s1 = s2 = math.inf
    k = 0
    for e in range(wi[0, H_NE]):
        se, out2 = _element_distance(D, wf, wi, e, x0, x1, x2)
        se = max(se / l0, 0.0)
        if out2 == 0.0 and se < band:
            if se < s0:
                s2, s1, s0 = s1, s0, se
            elif se < s1:
                s2, s1 = s1, se
            elif se < s2:
                s2 = se
            k += 1
    if k > D:
        k = D
    v = 0.0
    if k > 0:
        rp = wi[0, H_RPOLY]
        for t in range(wi[0, H_NT]):
            q = (k - 1) * 20 + t
            c = wf[rp + q // PER_ROW, q % PER_ROW]
            if c != 0.0:
                m = 1.0
                for _ in range(wi[1 + t, 2]):
                    m *= s0
                if k > 1:
                    for _ in range(wi[1 + t, 3]):
                        m *= s1
                if k > 2:
                    for _ in range(wi[1 + t, 4]):
                        m *= s2
                v += c * m
    return max(v, 0.0)


@njit(**KW)
def _ol_density(D, i, X, wf, wi, wp):
    """Z_n(x_i): the removed layers' number density (eq 19-21), exact table or polynomial."""
    x0, x1, x2 = _coords(D, i, X)
    if wp.polynomial != 0.0:
        return _poly_density(D, wf, wi, wp, x0, x1, x2)
    return _table_sum(D, wf, wi, wp, x0, x1, x2, C_DENS, False)


@njit(inline="always", **KW)
def _table_sum(D, wf, wi, wp, x0, x1, x2, comp, skip_density_only):
    """Sum over the boxes within reach and their 2^D orthants of the table component ``comp`` at
    (x0, x1, x2); ``skip_density_only`` skips the boxes flagged density-only (column 0 of their
    rows in ``wi``)."""
    reach = wp.reach
    rb = wi[0, H_RBOX]
    y0, y_per, npl, n, inv_l0 = _table_geometry(wf, wi, wp)
    z = 0.0
    for b in range(wi[0, H_NB]):
        if (skip_density_only and wi[1 + b, 0] != 0) or not _box_near(D, wf, rb + b, x0, x1, x2, reach):
            continue
        ax, bx, cx = _box_axes(D, wf, rb + b, x0, x1, x2, y0, y_per, npl, n, inv_l0)
        for s in range(1 << D):
            ok, base, f0, f1, f2, sign = _pick(D, s, ax, bx, cx, n)
            if ok:
                z += sign * _tval(D, wf, base, n, f0, f1, f2, comp)
    return z


@njit(**KW)
def _ol_laplacian(D, i, X, U, wf, wi, wp):
    """Eq 26 with a wall at rest: (0 - u_i) Z_l(x_i), unscaled."""
    x0, x1, x2 = _coords(D, i, X)
    z = _table_sum(D, wf, wi, wp, x0, x1, x2, C_LAP, True) * wp.lap_scale
    return -z * U[0, i], -z * U[1, i], (-z * U[2, i] if D > 2 else 0.0)


@njit(inline="always", **KW)
def _box_range(wf, r, D, k, xk, reach, l0):
    """Index range [m0, m1] of the lattice points of the box in wf row r along axis k within
    ``reach`` of xk ."""
    lo = wf[r, k]
    nk = int(round((wf[r, D + k] - lo) / l0))
    m0 = max(0, int(math.ceil((xk - reach - lo) / l0 - 0.5)))
    m1 = min(nk - 1, int(math.floor((xk + reach - lo) / l0 - 0.5)))
    return m0, m1


@njit(**KW)
def _ol_gradient(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    """Eq 27-29: the pressure points of the removed layers, unscaled (the engine multiplies by
    d/n0): ``(a_i + P~_i) G + rho M g`` in closed form, or the explicit sum with each point's
    pressure clipped at 0 where the lowest point within reach would be negative."""
    x0, x1, x2 = _coords(D, i, X)
    reach = wp.reach
    rb = wi[0, H_RBOX]
    y0, y_per, npl, n, inv_l0 = _table_geometry(wf, wi, wp)
    nb = wi[0, H_NB]
    any_box = False
    G0 = G1 = G2 = 0.0
    M00 = M01 = M02 = M11 = M12 = M22 = 0.0
    for b in range(nb):
        if wi[1 + b, 0] != 0 or not _box_near(D, wf, rb + b, x0, x1, x2, reach):
            continue
        any_box = True
        ax, bx, cx = _box_axes(D, wf, rb + b, x0, x1, x2, y0, y_per, npl, n, inv_l0)
        for s in range(1 << D):
            ok, base, f0, f1, f2, sign = _pick(D, s, ax, bx, cx, n)
            if ok:
                G0 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G)
                G1 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 1)
                if D == 2:
                    M00 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 2)
                    M01 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 3)
                    M11 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 4)
                else:
                    G2 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 2)
                    M00 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 3)
                    M01 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 4)
                    M02 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 5)
                    M11 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 6)
                    M12 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 7)
                    M22 += sign * _tval(D, wf, base, n, f0, f1, f2, C_G + 8)
    r0 = r1 = r2_ = 0.0
    if any_box:
        l0 = wp.l0
        rho = wp.density
        re = wp.re_gradient
        re2 = re * re
        floor = wp.floor
        g0, g1, g2 = wp.g0, wp.g1, wp.g2
        # P~_i: the first-layer wall particles' pressures carried hydrostatically to x_i
        sw, sp = carried_sums(D, i, X, P, nbr, qa, qb, re, re2, rho, g0, g1, g2, floor)
        p_wall = sp / sw if sw > 0.0 else P[i]
        if grad_model == 0:
            a = P[i]
        elif grad_model == 1:
            a = -pmin[i]
        else:
            a = P[i] - 2.0 * pmin[i]
        # the lowest pressure point within reach ; the points lie
        # in the cube of half-width re around x_i, so p_wall - rho re sum|g_k| bounds it from
        # below: when that bound is positive (a margin covers rounding), the search is skipped
        low = math.inf
        bound = p_wall - rho * re * (abs(g0) + abs(g1) + abs(g2)) * (1.0 + 1e-9)
        for b in range(nb if bound < 0.0 else 0):
            if wi[1 + b, 0] != 0 or not _box_near(D, wf, rb + b, x0, x1, x2, re):  # no point within reach
                continue
            r = rb + b
            v = 0.0
            empty = False
            for k in range(D):
                xk = x0 if k == 0 else (x1 if k == 1 else x2)
                gk = g0 if k == 0 else (g1 if k == 1 else g2)
                m0, m1 = _box_range(wf, r, D, k, xk, re, l0)
                if m1 < m0:
                    empty = True
                m = m0 if gk > 0.0 else m1
                v += gk * (wf[r, k] + (m + 0.5) * l0 - xk)
            if not empty:
                low = min(low, p_wall + rho * v)
        if low >= 0.0:
            base = a + p_wall
            G0 /= l0
            G1 /= l0
            G2 /= l0
            if D == 2:
                r0 = base * G0 + rho * (M00 * g0 + M01 * g1)
                r1 = base * G1 + rho * (M01 * g0 + M11 * g1)
            else:
                r0 = base * G0 + rho * (M00 * g0 + M01 * g1 + M02 * g2)
                r1 = base * G1 + rho * (M01 * g0 + M11 * g1 + M12 * g2)
                r2_ = base * G2 + rho * (M02 * g0 + M12 * g1 + M22 * g2)
        else:
            for b in range(nb):
                if wi[1 + b, 0] != 0 or not _box_near(D, wf, rb + b, x0, x1, x2, re):
                    continue
                r = rb + b
                a0, b0 = _box_range(wf, r, D, 0, x0, re, l0)
                a1, b1 = _box_range(wf, r, D, 1, x1, re, l0)
                a2, b2 = 0, 0
                if D > 2:
                    a2, b2 = _box_range(wf, r, D, 2, x2, re, l0)
                for ma in range(a0, b0 + 1):
                    e0 = wf[r, 0] + (ma + 0.5) * l0 - x0
                    for mb in range(a1, b1 + 1):
                        e1 = wf[r, 1] + (mb + 0.5) * l0 - x1
                        for mc in range(a2, b2 + 1):
                            e2 = wf[r, 2] + (mc + 0.5) * l0 - x2 if D > 2 else 0.0
                            rr = e0 * e0 + e1 * e1 + e2 * e2
                            h = g0 * e0 + g1 * e1 + g2 * e2
                            if rr < re2 and rr > 0.0:
                                pv = max(p_wall + rho * h, 0.0)
                                f = (a + pv) * weight(math.sqrt(1.0 / rr), re) / rr
                                r0 += f * e0
                                r1 += f * e1
                                r2_ += f * e2
    return r0, r1, r2_


@njit(**KW)
def _ol_constrain(D, i, X, U, slot, record, wf, wi, wp):
    """``f_imp`` : a particle facing a wall element closer
    than d_min goes back to d_min and reverses (1 + e) of its velocity towards the wall; with
    ``record`` the closest approach before the correction and the activations are kept."""
    x0, x1, x2 = _coords(D, i, X)
    dmin = wp.min_distance
    band = wp.l0
    rest = wp.restitution
    rpl = wi[0, H_RPLANE]
    closest = math.inf
    hits = 0
    for e in range(wi[0, H_NE]):
        rp = rpl + e
        pd = -wf[rp, D] + wf[rp, 0] * x0 + wf[rp, 1] * x1
        if D > 2:
            pd += wf[rp, 2] * x2
        if abs(pd) >= band:  # cheap rejection: farther than l0
            continue
        s, out2 = _element_distance(D, wf, wi, e, x0, x1, x2)
        if out2 > 0.0:
            continue
        if s < closest:
            closest = s
        if s < dmin:
            n0, n1 = wf[rp, 0], wf[rp, 1]
            n2 = wf[rp, 2] if D > 2 else 0.0
            x0 += (dmin - s) * n0
            x1 += (dmin - s) * n1
            un = U[0, i] * n0 + U[1, i] * n1
            if D > 2:
                x2 += (dmin - s) * n2
                un += U[2, i] * n2
            if un < 0.0:
                U[0, i] -= (1.0 + rest) * un * n0
                U[1, i] -= (1.0 + rest) * un * n1
                if D > 2:
                    U[2, i] -= (1.0 + rest) * un * n2
            hits += 1
            X[0, i] = x0
            X[1, i] = x1
            if D > 2:
                X[2, i] = x2
    if record:
        if hits > 0:
            rc = wi[0, H_RCONT] + slot // WI_W
            wi[rc, slot % WI_W] += hits
        if closest < math.inf:
            nc = wi[0, H_NC]
            rw = wi[0, H_RWMIN] + slot // nc
            if closest < wf[rw, slot % nc]:
                wf[rw, slot % nc] = closest


# -- quick tests, inlined: most particles are out of reach of every wall ---------------------------
@njit(inline="always", **KW)
def _mask(D, i, X, wf, wi, wp):
    """Bits ``MASK_*`` of the near-wall mask cell of particle i: a conservative superset of where
    each exact test below can succeed (0 outside the mask's grid, and for a non-finite position)."""
    inv = wp.mask_inv
    x0 = (X[0, i] - wp.mask_lo0) * inv
    x1 = (X[1, i] - wp.mask_lo1) * inv
    x2 = (X[2, i] - wp.mask_lo2) * inv if D > 2 else 0.0
    d0, d1, d2 = wi[0, H_MD0], wi[0, H_MD1], wi[0, H_MD2]
    inside = (x0 >= 0.0) & (x0 < d0) & (x1 >= 0.0) & (x1 < d1)
    if D > 2:
        inside = inside & (x2 >= 0.0) & (x2 < d2)
    bits = 0
    if inside:
        c = int(x0) * d1 + int(x1)
        if D > 2:
            c = c * d2 + int(x2)
        bits = wi[wi[0, H_RMASK] + c // WI_W, c % WI_W]
    return bits


@njit(inline="always", **KW)
def _near_any_box(D, i, X, wf, wi, wp, density):
    """Is particle i within the table reach (cube) of a virtual box (``density``: any box, else
    the pressure-carrying ones)? The exact test that ``_mask`` stands in for (tests)."""
    x0, x1, x2 = _coords(D, i, X)
    reach = wp.reach
    rb = wi[0, H_RBOX]
    near = False
    for b in range(wi[0, H_NB]):
        if density or wi[1 + b, 0] == 0:
            near = near | _box_near(D, wf, rb + b, x0, x1, x2, reach)
    return near


# -- the terms (emps.walls.hooks) ----------------------------------------------------------------
@njit(inline="always", **KW)
def density(D, i, X, wf, wi, wp):
    """Z_n(x_i), the removed layers' number density (eq 19-21), where the mask allows it."""
    v = 0.0
    if wp.polynomial != 0.0 or (_mask(D, i, X, wf, wi, wp) & MASK_ANY_BOX):
        v = _ol_density(D, i, X, wf, wi, wp)
    return v


@njit(inline="always", **KW)
def laplacian(D, i, X, U, wf, wi, wp):
    """Eq 26 with a wall at rest, unscaled, where the mask allows it."""
    v0 = v1 = v2 = 0.0
    if _mask(D, i, X, wf, wi, wp) & MASK_PRESSURE_BOX:
        v0, v1, v2 = _ol_laplacian(D, i, X, U, wf, wi, wp)
    return v0, v1, v2


@njit(inline="always", **KW)
def gradient(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    """Eq 27-29, unscaled, where the mask allows it."""
    v0 = v1 = v2 = 0.0
    if _mask(D, i, X, wf, wi, wp) & MASK_PRESSURE_BOX:
        v0, v1, v2 = _ol_gradient(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp)
    return v0, v1, v2


@njit(inline="always", **KW)
def collision(D, i, X, U, dist, restitution, wf, wi, wp):
    """None: the one-layer wall keeps particles off by ``constrain`` (``f_imp``)."""
    return 0.0, 0.0, 0.0, False


@njit(inline="always", **KW)
def constrain(D, i, X, U, slot, record, wf, wi, wp):
    """``f_imp`` where the mask allows it."""
    if _mask(D, i, X, wf, wi, wp) & MASK_ELEMENT:
        _ol_constrain(D, i, X, U, slot, record, wf, wi, wp)


@njit(**KW)
def sample_density(X, wf, wi, wp, out):
    """``out[i]`` = Z_n at the points ``X`` ``[d, m]`` (m) from the data's table or polynomial
    (``emps wallfit``; not a pass of the step)."""
    D = X.shape[0]
    for i in range(X.shape[1]):
        out[i] = _ol_density(D, i, X, wf, wi, wp)
