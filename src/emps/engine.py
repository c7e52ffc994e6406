"""The fast engine: the E-MPS step of ``stepper`` fused into a few compiled passes, many steps
per call, particles re-sorted by cell at list rebuilds.

Same method as ``stepper.predict`` / ``stepper.correct`` (docs/method.md, "Time step"); only the
order of the floating-point sums differs (rounding). One step is four pair passes over the lists,
each one parallel region, gather-style (particle i writes only its own slots):

1. ``predict`` at x^k: the Laplacian of u, then u* and x* (eq 10-11), written to the second
   buffer (``X2``, ``U2``); the largest move since the last list build;
2. ``density`` at x*: the number density (eq 5) and, in the same loop over the neighbours, the
   too-close check; pressures P(n*) of the fluid; the collision velocity changes (Jacobi-style).
   The few particles that collide are then moved (x** = x* + dt du) and the number density (and
   pressure) of every particle whose list holds a moved particle is recomputed at x**: the result
   is exactly that of a density pass after the collision pass, without a second full pass;
3. ``walls``: wall-particle pressures from the fluid around them; with ``pressure.smoothing``
   the fluid pressures blended with their neighbours' (``smooth``); the neighbourhood minimum
   of P for the ``min`` and ``cmps`` gradients;
4. ``correct`` at x**: the pressure gradient, u^{k+1} and x^{k+1} back into the first buffer,
   the largest speed (time step, instability), out-of-domain particles, the largest move.

The driver ``advance`` runs whole steps inside compiled code, choosing dt exactly like
``stepper.TimeStep`` and shortening the step that reaches ``t_stop``; it returns to Python only
to rebuild the lists (every ``neighbours.interval`` steps, or early when a particle has moved
more than skin/2 since the last build, checked at every stage's positions), when fluid particles
leave the domain, when the run goes unstable, or at ``t_stop`` / after ``max_steps``.
The step is a small state machine (``phase``) so that a rebuild in the middle of a step resumes
where it stopped.

Positions and velocities are structure-of-arrays ``[d, n]`` (``Particles.xt`` / ``ut``).
Dimension-generic code is compiled once per dimension: each pass branches on ``d`` and calls an
inlined row function with ``d`` as a constant, which LLVM unrolls and vectorises.

Plug-in point for wall models: ``walls/terms.py`` (per-particle terms added in passes 1, 2, 4,
and a constraint on each particle's own position after the position updates of passes 1 and 4:
the one-layer wall's ``f_imp``). Speeds are taken before that constraint, moves and the domain
check after it, as in the reference step.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from .celllists import CellGrid, bin_static, build_lists, permute_columns, permute_vector, sort_fluid
from .kernel import lattice_offsets
from .operators import GRAD_SUM, LAP_STANDARD
from .pairs import carried_sums, offset
from .particles import OUT
from .pressure import pressure_of
from .walls.terms import WI_W, collision_term, constrain_term, density_term, gradient_term, laplacian_term

# Only reassociation (vectorised sums) and contraction (FMA): results depend on rounding only,
# never on NaN/inf assumptions, and are the same on any number of threads (same code per row).
FASTMATH = {"reassoc", "nsz", "contract"}
KW = dict(cache=True, fastmath=FASTMATH, error_model="numpy")

# float parameters (fp)
F_CFL_L0, F_C, F_VISC_LIMIT, F_MAX_STEP, F_FIXED, F_NU, F_RHO, F_G = 0, 1, 2, 3, 4, 5, 6, 7  # G: 7..9
F_RE_L, F_RE_N, F_RE_G, F_COEF_L, F_COEF_G, F_COL, F_REST, F_FLOOR, F_HALF_SKIN, F_VMAX = range(10, 20)
F_LO, F_HI, F_PRM = 20, 23, 26  # 3, 3 and 5 entries
F_INV_H, F_RLIST = 31, 32  # cell grid: 1 / cell size, list radius
F_SMOOTH = 33  # pressure.smoothing
N_FP = 34
# int parameters (ip)
I_LAP, I_GRAD, I_PCODE, I_WALL, I_INTERVAL, I_NF, I_NLIST, I_STRIDE, I_REACH, I_WALLWALL, I_EXTRA = range(11)
N_IP = 11
# float state (st)
S_T, S_DT, S_UMAX, S_DTMIN, S_DTMAX, S_DISP = range(6)
N_ST = 6
# int state (si)
J_STEPS, J_SINCE, J_PHASE, J_NACT, J_FULL, J_CLAMPED, J_NOUT, J_NMOVED, J_BUILDS, J_EARLY = range(10)
N_SI = 10
# reasons advance() returns
STOP, REBUILD, LEFT_DOMAIN, UNSTABLE, PAUSE = 0, 1, 2, 3, 4
SERIAL_ROWS = 256  # recompute fewer affected rows than this without a parallel region
REASONS = {STOP: "stop", REBUILD: "rebuild", LEFT_DOMAIN: "left-domain", UNSTABLE: "unstable", PAUSE: "pause"}


# ---------------------------------------------------------------------------------------------
# row functions (inlined; D is a compile-time constant where they are called)

@njit(inline="always", **KW)
def _lap_row(D, model, i, X, U, nbr, a, b_fluid, b, re, re2):
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    s0 = s1 = s2 = 0.0
    if model == LAP_STANDARD:
        for q in range(a, b_fluid):
            j = nbr[q]
            d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
            g = re / math.sqrt(r2) - 1.0
            g = g if (r2 < re2) & (r2 > 0.0) else 0.0
            s0 += g * (U[0, j] - u0)
            s1 += g * (U[1, j] - u1)
            if D > 2:
                s2 += g * (U[2, j] - u2)
        # wall particles: zero velocity, so (u_j - u_i) g = -u_i g (no velocity loads)
        sg = 0.0
        for q in range(b_fluid, b):
            j = nbr[q]
            d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
            g = re / math.sqrt(r2) - 1.0
            sg += g if (r2 < re2) & (r2 > 0.0) else 0.0
        s0 -= sg * u0
        s1 -= sg * u1
        s2 -= sg * u2
    else:
        for q in range(a, b):
            j = nbr[q]
            d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
            r = math.sqrt(r2)
            g = re / (r * r * r)
            g = g if (r2 < re2) & (r2 > 0.0) else 0.0
            s0 += g * (U[0, j] - u0)
            s1 += g * (U[1, j] - u1)
            if D > 2:
                s2 += g * (U[2, j] - u2)
    return s0, s1, s2


@njit(inline="always", **KW)
def _density_row(D, i, X, nbr, a, b, re, re2, c2):
    """(sum of w within re, number of neighbours closer than the collision distance)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    s = 0.0
    close = 0
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        w = re / math.sqrt(r2) - 1.0
        s += w if (r2 < re2) & (r2 > 0.0) else 0.0
        close += 1 if (r2 < c2) & (r2 > 0.0) else 0
    return s, close


@njit(inline="always", **KW)
def _collision_row(D, i, X, U, nbr, a, b_fluid, b, c2, e):
    """Velocity change of i from its approaching too-close neighbours (equal masses: half of the
    exchange with a fluid neighbour, all of it against a fixed particle)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    du0 = du1 = du2 = 0.0
    hit = False
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        if r2 >= c2 or r2 == 0.0:
            continue
        r = math.sqrt(r2)
        vn = (u0 - U[0, j]) * d0 + (u1 - U[1, j]) * d1
        if D > 2:
            vn += (u2 - U[2, j]) * d2
        vn /= r
        if vn > 0.0:
            share = 0.5 if q < b_fluid else 1.0
            f = (1.0 + e) * share * vn
            du0 -= f * d0 / r
            du1 -= f * d1 / r
            if D > 2:
                du2 -= f * d2 / r
            hit = True
    return du0, du1, du2, hit


@njit(inline="always", **KW)
def _grad_row(D, model, i, X, P, pmin, nbr, a, b, re, re2):
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    pi = P[i]
    s0 = s1 = s2 = 0.0
    if model == GRAD_SUM:
        for q in range(a, b):
            j = nbr[q]
            d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
            ir2 = 1.0 / r2
            f = (pi + P[j]) * (re * math.sqrt(ir2) - 1.0) * ir2  # (P_i + P_j) w(r) / r^2
            f = f if (r2 < re2) & (r2 > 0.0) else 0.0
            s0 += f * d0
            s1 += f * d1
            if D > 2:
                s2 += f * d2
    else:
        pmi = pmin[i]
        for q in range(a, b):
            j = nbr[q]
            d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
            if model == 1:  # min
                pair = P[j] - pmi
            else:  # cmps, eq 13
                pair = (pi + P[j]) - (pmi + pmin[j])
            ir2 = 1.0 / r2
            f = pair * (re * math.sqrt(ir2) - 1.0) * ir2
            f = f if (r2 < re2) & (r2 > 0.0) else 0.0
            s0 += f * d0
            s1 += f * d1
            if D > 2:
                s2 += f * d2
    return s0, s1, s2


@njit(inline="always", **KW)
def _wall_row(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor):
    sw, sp = carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor)
    v = sp / sw if sw > 0.0 else 0.0
    return v if v > 0.0 else 0.0


@njit(inline="always", **KW)
def _smooth_row(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor, alpha):
    """Blend of P_i with the kernel average of the carriers around i (``operators.smooth_pressure``)."""
    sw, sp = carried_sums(D, i, X, P, nbr, a, b, re, re2, rho, g0, g1, g2, floor)
    if sw > 0.0:
        v = sp / sw
        return (1.0 - alpha) * P[i] + alpha * (v if v > 0.0 else 0.0)
    return P[i]


@njit(inline="always", **KW)
def _pmin_row(i, X, P, nbr, a, b, re2):
    D = X.shape[0]
    m = P[i]
    for q in range(a, b):
        j = nbr[q]
        r2 = 0.0
        for k in range(D):
            dk = X[k, j] - X[k, i]
            r2 += dk * dk
        if r2 < re2 and P[j] < m:
            m = P[j]
    return m


# ---------------------------------------------------------------------------------------------
# passes (one parallel region each)

@njit(inline="always", **KW)
def _predict_one(D, i, X, U, X2, U2, Xref, nbr, cnt, stride, fp, ip, dt, wf, wi):
    re = fp[F_RE_L]
    a = i * stride
    s0, s1, s2 = _lap_row(D, ip[I_LAP], i, X, U, nbr, a, a + cnt[0, i], a + cnt[1, i], re, re * re)
    w0, w1, w2 = laplacian_term(ip[I_WALL], D, i, X, U, wf, wi)
    coef = fp[F_COEF_L]
    nu = fp[F_NU]
    disp = 0.0
    lap = ((s0 + w0) * coef, (s1 + w1) * coef, (s2 + w2) * coef)
    for k in range(D):
        u = U[k, i] + dt * (nu * lap[k] + fp[F_G + k])
        U2[k, i] = u
        X2[k, i] = X[k, i] + dt * u
    constrain_term(ip[I_WALL], D, i, X2, U2, i, False, wf, wi)
    for k in range(D):
        dx = X2[k, i] - Xref[k, i]
        disp += dx * dx
    return disp


@njit(parallel=True, **KW)
def pass_predict(X, U, X2, U2, Xref, nbr, cnt, stride, n_act, fp, ip, dt, wf, wi):
    """Pass 1; returns the largest squared move of x* since the last list build (m^2)."""
    dmax = 0.0
    if X.shape[0] == 2:
        for i in prange(n_act):
            dmax = max(dmax, _predict_one(2, i, X, U, X2, U2, Xref, nbr, cnt, stride, fp, ip, dt, wf, wi))
    else:
        for i in prange(n_act):
            dmax = max(dmax, _predict_one(3, i, X, U, X2, U2, Xref, nbr, cnt, stride, fp, ip, dt, wf, wi))
    return dmax


@njit(inline="always", **KW)
def _density_one(D, i, X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, collide):
    re = fp[F_RE_N]
    col = fp[F_COL]
    c2 = col * col
    a = i * stride
    s, close = _density_row(D, i, X, nbr, a, a + cnt[2, i], re, re * re, c2)
    n = s + density_term(ip[I_WALL], D, i, X, wf, wi)
    N[i] = n
    P[i] = pressure_of(n, ip[I_PCODE], fp[F_PRM:F_PRM + 5])
    if not collide:
        return 0
    hit = False
    du0 = du1 = du2 = 0.0
    if close > 0:
        du0, du1, du2, hit = _collision_row(D, i, X, U, nbr, a, a + cnt[0, i], a + cnt[2, i], c2, fp[F_REST])
    v0, v1, v2, whit = collision_term(ip[I_WALL], D, i, X, U, col, fp[F_REST], wf, wi)
    if whit:
        du0 += v0
        du1 += v1
        du2 += v2
        hit = True
    DU[0, i] = du0
    DU[1, i] = du1
    if D > 2:
        DU[2, i] = du2
    moved[i] = 1 if hit else 0
    return 1 if hit else 0


@njit(parallel=True, **KW)
def pass_density(X, U, N, P, DU, moved, nbr, cnt, stride, n_act, fp, ip, wf, wi):
    """Pass 2 at x*: n, P and the collision changes of every active fluid particle; returns the
    number of particles that collide."""
    hits = 0
    if X.shape[0] == 2:
        for i in prange(n_act):
            hits += _density_one(2, i, X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, True)
    else:
        for i in prange(n_act):
            hits += _density_one(3, i, X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, True)
    return hits


@njit(parallel=True, **KW)
def pass_density_rows(X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, fp, ip, wf, wi):
    """n and P (no collision) of the particles ``rows[:n_rows]``."""
    if X.shape[0] == 2:
        for r in prange(n_rows):
            _density_one(2, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, False)
    else:
        for r in prange(n_rows):
            _density_one(3, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, False)


@njit(**KW)
def _density_rows_serial(X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, fp, ip, wf, wi):
    if X.shape[0] == 2:
        for r in range(n_rows):
            _density_one(2, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, False)
    else:
        for r in range(n_rows):
            _density_one(3, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, fp, ip, wf, wi, False)


@njit(parallel=True, **KW)
def pass_walls(X, P, pmin, nbr, cnt, stride, n_act, fp, ip):
    """Pass 3: wall pressures (kernel average of the fluid around, hydrostatic correction), then
    for the ``min`` and ``cmps`` gradients the neighbourhood minimum of P."""
    nf, n_list = ip[I_NF], ip[I_NLIST]
    re = fp[F_RE_G]
    re2 = re * re
    rho = fp[F_RHO]
    g0, g1, g2 = fp[F_G], fp[F_G + 1], fp[F_G + 2]
    floor = fp[F_FLOOR]
    if X.shape[0] == 2:
        for i in prange(nf, n_list):
            P[i] = _wall_row(2, i, X, P, nbr, i * stride, i * stride + cnt[0, i], re, re2, rho, g0, g1, g2, floor)
    else:
        for i in prange(nf, n_list):
            P[i] = _wall_row(3, i, X, P, nbr, i * stride, i * stride + cnt[0, i], re, re2, rho, g0, g1, g2, floor)


@njit(parallel=True, **KW)
def pass_smooth(X, P, PS, nbr, cnt, stride, n_act, fp, ip):
    """Pressure smoothing of the active fluid (after the wall pressures): new values into ``PS``
    first, so that every average reads the unsmoothed pressures."""
    re = fp[F_RE_G]
    re2 = re * re
    rho = fp[F_RHO]
    g0, g1, g2 = fp[F_G], fp[F_G + 1], fp[F_G + 2]
    floor = fp[F_FLOOR]
    alpha = fp[F_SMOOTH]
    if X.shape[0] == 2:
        for i in prange(n_act):
            PS[i] = _smooth_row(2, i, X, P, nbr, i * stride, i * stride + cnt[1, i], re, re2, rho, g0, g1, g2,
                                floor, alpha)
    else:
        for i in prange(n_act):
            PS[i] = _smooth_row(3, i, X, P, nbr, i * stride, i * stride + cnt[1, i], re, re2, rho, g0, g1, g2,
                                floor, alpha)
    for i in prange(n_act):
        P[i] = PS[i]


@njit(parallel=True, **KW)
def pass_pmin(X, P, pmin, nbr, cnt, stride, n_act, fp, ip):
    nf, n_list = ip[I_NF], ip[I_NLIST]
    re = fp[F_RE_G]
    n_rows = n_act + n_list - nf
    for r in prange(n_rows):
        i = np.int64(r) if r < n_act else np.int64(nf + r - n_act)
        pmin[i] = _pmin_row(i, X, P, nbr, i * stride, i * stride + cnt[1, i], re * re)


@njit(inline="always", **KW)
def _correct_one(D, i, X2, U2, X, U, Xref, outflag, ids, P, pmin, nbr, cnt, stride, fp, ip, dt, wf, wi):
    re = fp[F_RE_G]
    a = i * stride
    s0, s1, s2 = _grad_row(D, ip[I_GRAD], i, X2, P, pmin, nbr, a, a + cnt[1, i], re, re * re)
    w0, w1, w2 = gradient_term(ip[I_WALL], D, i, X2, P, pmin, ip[I_GRAD], nbr, a + cnt[0, i], a + cnt[1, i], wf, wi)
    coef = fp[F_COEF_G]
    grad = ((s0 + w0) * coef, (s1 + w1) * coef, (s2 + w2) * coef)
    rho = fp[F_RHO]
    speed2 = 0.0
    disp = 0.0
    inside = True
    for k in range(D):
        du = -dt / rho * grad[k]
        u = U2[k, i] + du
        U[k, i] = u
        X[k, i] = X2[k, i] + dt * du
        speed2 += u * u
    # the speed is the one before the wall constraint (as in the reference step)
    constrain_term(ip[I_WALL], D, i, X, U, ids[i], True, wf, wi)
    for k in range(D):
        x = X[k, i]
        dx = x - Xref[k, i]
        disp += dx * dx
        if not (x >= fp[F_LO + k] and x <= fp[F_HI + k]):
            inside = False
    outflag[i] = 0 if inside else 1
    return math.sqrt(speed2), disp, 0 if inside else 1


@njit(parallel=True, **KW)
def pass_correct(X2, U2, X, U, Xref, outflag, ids, P, pmin, nbr, cnt, stride, n_act, fp, ip, dt, wf, wi):
    """Pass 4 at x**: returns (largest speed, number of non-finite speeds, largest squared move,
    number of particles outside the domain, flagged in ``outflag``)."""
    vmax = 0.0
    bad = 0
    dmax = 0.0
    out = 0
    if X.shape[0] == 2:
        for i in prange(n_act):
            v, d, o = _correct_one(2, i, X2, U2, X, U, Xref, outflag, ids, P, pmin, nbr, cnt, stride, fp, ip, dt, wf, wi)
            vmax = max(vmax, v)
            bad += 0 if v == v else 1
            dmax = max(dmax, d)
            out += o
    else:
        for i in prange(n_act):
            v, d, o = _correct_one(3, i, X2, U2, X, U, Xref, outflag, ids, P, pmin, nbr, cnt, stride, fp, ip, dt, wf, wi)
            vmax = max(vmax, v)
            bad += 0 if v == v else 1
            dmax = max(dmax, d)
            out += o
    return vmax, bad, dmax, out


# ---------------------------------------------------------------------------------------------
# the driver

@njit(cache=True, error_model="numpy")
def _apply_collisions(X2, U2, Xref, DU, moved, n_act, dt, mlist):
    """Move the colliding particles (x** = x* + dt du, u** = u* + du); returns (how many, the
    largest squared move of those since the last build)."""
    D = X2.shape[0]
    k = 0
    dmax = 0.0
    for i in range(n_act):
        if moved[i]:
            mlist[k] = i
            k += 1
            disp = 0.0
            for c in range(D):
                X2[c, i] += dt * DU[c, i]
                U2[c, i] += DU[c, i]
                dx = X2[c, i] - Xref[c, i]
                disp += dx * dx
            dmax = max(dmax, disp)
    return k, dmax


@njit(cache=True)
def _affected_rows(mlist, n_moved, nbr, cnt, stride, aff, alist):
    """Fluid rows whose number density changes when the particles ``mlist`` move: the moved
    particles and the fluid in their lists (lists are symmetric)."""
    na = 0
    for t in range(n_moved):
        i = mlist[t]
        if not aff[i]:
            aff[i] = 1
            alist[na] = i
            na += 1
        for q in range(i * stride, i * stride + cnt[0, i]):
            j = nbr[q]
            if not aff[j]:
                aff[j] = 1
                alist[na] = j
                na += 1
    for t in range(na):
        aff[alist[t]] = 0
    return na


@njit(cache=True)
def resort(X, U, X2, U2, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, fp, ip, si, grid, early):
    """Re-sort the fluid by cell (every per-particle array alike, the moved list renumbered) and
    rebuild the lists at the positions ``X`` of the current stage (``U`` its velocities; the
    other buffers are permuted too). Returns False if a row did not fit in the stride (the lists
    are then incomplete: grow ``nbr`` and call again)."""
    lo, dims, f_start, w_start, w_items, d_start, d_items, order, cells, tmp_f, tmp_i, tmp_b = grid
    nf = ip[I_NF]
    inv_h = fp[F_INV_H]
    n_act = sort_fluid(X, kind, nf, lo, inv_h, dims, order, f_start, cells)
    nm = si[J_NMOVED]
    if nm > 0:  # renumber the moved particles of the current step (tmp_i: old slot -> new slot)
        for s in range(nf):
            tmp_i[order[s]] = s
        for t in range(nm):
            mlist[t] = tmp_i[mlist[t]]
    permute_columns(X, order, nf, tmp_f)
    permute_columns(U, order, nf, tmp_f)
    permute_columns(X2, order, nf, tmp_f)
    permute_columns(U2, order, nf, tmp_f)
    permute_columns(DU, order, nf, tmp_f)
    permute_vector(P, order, nf, tmp_f)
    permute_vector(N, order, nf, tmp_f)
    permute_vector(ids, order, nf, tmp_i)
    permute_vector(kind, order, nf, tmp_b)
    permute_vector(moved, order, nf, tmp_b)
    longest = build_lists(X, n_act, nf, ip[I_NLIST], lo, inv_h, dims, ip[I_REACH], fp[F_RLIST], f_start, w_start,
                          w_items, d_start, d_items, ip[I_STRIDE], nbr, cnt, ip[I_WALLWALL] != 0)
    for k in range(X.shape[0]):
        for i in range(nf):
            Xref[k, i] = X[k, i]
    si[J_NACT] = n_act
    si[J_SINCE] = 0
    si[J_BUILDS] += 1
    if early:
        si[J_EARLY] += 1
    return longest <= ip[I_STRIDE]


@njit(cache=True, error_model="numpy", nogil=True)
def advance(X, U, X2, U2, Xref, kind, N, P, pmin, PS, DU, moved, outflag, mlist, aff, alist, ids,
            nbr, cnt, fp, ip, st, si, wf, wi, grid, t_stop, max_steps, dt_given, max_phases):
    """Run steps until ``t_stop`` (the step that reaches it is shortened to land on it), after
    ``max_steps`` steps, or until Python is needed; returns the reason (``REASONS``).

    ``dt_given > 0`` forces that step (``Simulation.step``); otherwise dt follows the time-step
    rule. ``max_phases > 0`` pauses after that many stages (tests). List rebuilds are done here
    unless a wall model registered extra per-particle arrays (then Python permutes them too) or
    the stride must grow: then ``REBUILD`` is returned. Releases the GIL (the writer thread
    writes output files meanwhile)."""
    stride = ip[I_STRIDE]
    half_skin2 = fp[F_HALF_SKIN] * fp[F_HALF_SKIN]
    done = 0
    phases = 0
    while True:
        if max_phases > 0 and phases >= max_phases:
            return PAUSE
        phases += 1
        ph = si[J_PHASE]
        if ph == 0:
            if done >= max_steps:
                return STOP
            if si[J_SINCE] >= ip[I_INTERVAL]:
                if ip[I_EXTRA] or not resort(X, U, X2, U2, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, fp, ip,
                                             si, grid, False):
                    return REBUILD
            n_act = si[J_NACT]
            t = st[S_T]
            if dt_given > 0.0:
                dt = dt_given
            elif fp[F_FIXED] > 0.0:
                dt = fp[F_FIXED]
            else:
                dt = min(fp[F_CFL_L0] / (fp[F_C] + st[S_UMAX]), fp[F_VISC_LIMIT], fp[F_MAX_STEP])
            clamped = t + dt >= t_stop * (1 - 1e-12)
            if clamped:
                dt = t_stop - t
            st[S_DT] = dt
            si[J_CLAMPED] = 1 if clamped else 0
            dmax = pass_predict(X, U, X2, U2, Xref, nbr, cnt, stride, n_act, fp, ip, dt, wf, wi)
            si[J_PHASE] = 1
            if dmax > half_skin2:
                if ip[I_EXTRA] or not resort(X2, U2, X, U, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, fp, ip,
                                             si, grid, True):
                    return REBUILD
        elif ph == 1:
            n_act = si[J_NACT]
            dt = st[S_DT]
            hits = pass_density(X2, U2, N, P, DU, moved, nbr, cnt, stride, n_act, fp, ip, wf, wi)
            si[J_NMOVED] = 0
            si[J_PHASE] = 3
            if hits > 0:
                nm, dmax = _apply_collisions(X2, U2, Xref, DU, moved, n_act, dt, mlist)
                si[J_NMOVED] = nm
                si[J_PHASE] = 2
                if dmax > half_skin2:
                    si[J_FULL] = 1
                    if ip[I_EXTRA] or not resort(X2, U2, X, U, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, fp,
                                                 ip, si, grid, True):
                        return REBUILD
        elif ph == 2:
            n_act = si[J_NACT]
            if si[J_FULL]:
                for t_ in range(n_act):
                    alist[t_] = t_
                na = n_act
                si[J_FULL] = 0
            else:
                na = _affected_rows(mlist, si[J_NMOVED], nbr, cnt, stride, aff, alist)
            if na > SERIAL_ROWS:
                pass_density_rows(X2, U2, N, P, DU, moved, nbr, cnt, stride, alist, na, fp, ip, wf, wi)
            else:  # a handful of rows: not worth waking the threads
                _density_rows_serial(X2, U2, N, P, DU, moved, nbr, cnt, stride, alist, na, fp, ip, wf, wi)
            si[J_PHASE] = 3
        else:
            n_act = si[J_NACT]
            dt = st[S_DT]
            pass_walls(X2, P, pmin, nbr, cnt, stride, n_act, fp, ip)
            if fp[F_SMOOTH] > 0.0:
                pass_smooth(X2, P, PS, nbr, cnt, stride, n_act, fp, ip)
            if ip[I_GRAD] != GRAD_SUM:
                pass_pmin(X2, P, pmin, nbr, cnt, stride, n_act, fp, ip)
            vmax, bad, dmax, out = pass_correct(X2, U2, X, U, Xref, outflag, ids, P, pmin, nbr, cnt, stride, n_act,
                                                fp, ip, dt, wf, wi)
            umax = vmax if bad == 0 else math.nan
            st[S_UMAX] = umax
            if si[J_CLAMPED]:
                st[S_T] = t_stop
            else:
                st[S_T] += dt
            si[J_STEPS] += 1
            si[J_SINCE] += 1
            st[S_DTMIN] = min(st[S_DTMIN], dt)
            st[S_DTMAX] = max(st[S_DTMAX], dt)
            st[S_DISP] = dmax
            si[J_PHASE] = 0
            done += 1
            si[J_NOUT] = out
            if not (umax <= fp[F_VMAX]):
                return UNSTABLE
            if out > 0:  # these particles become OUT (the lists must then be rebuilt)
                for i in range(n_act):
                    if outflag[i]:
                        kind[i] = OUT
                        N[i] = 0.0
                        P[i] = 0.0
                return LEFT_DOMAIN
            if dmax > half_skin2:
                if ip[I_EXTRA] or not resort(X, U, X2, U2, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, fp, ip,
                                             si, grid, True):
                    return REBUILD
            if si[J_CLAMPED]:
                return STOP


@njit(cache=True)
def _copy_fixed(X, X2, U, U2, nf):
    """Walls and dummies (slots >= nf) hold the same values in both buffers."""
    for k in range(X.shape[0]):
        for i in range(nf, X.shape[1]):
            X2[k, i] = X[k, i]
            U2[k, i] = U[k, i]


class Engine:
    """State, buffers and lists of the fast engine for one ``Simulation``.

    Works on the simulation's ``Particles`` in place: ``xt``, ``ut``, ``kind``, ``pressure``,
    ``number_density``, ``ids`` (original slot of each particle; outputs are written in that
    order). Extra per-fluid-particle arrays of a wall model can be registered in ``extra``
    (``[m, n_fluid]`` or ``[n_fluid]`` arrays): they are permuted with the particles."""

    def __init__(self, sim, cells_per_radius: int = 2):
        # Parallel kernels called from compiled code (the driver) need numba's threads started,
        # which only a call from Python does: get_num_threads() starts them.
        numba.get_num_threads()
        p = sim.particles
        case = sim.case
        self.sim = sim
        self.p = p
        d, n = p.xt.shape
        nf = p.n_fluid
        self.d, self.n, self.nf, self.n_list = d, n, nf, p.n_list
        self.r_list = max(sim.re_n, sim.re_g, sim.re_l) + case.neighbours.skin * sim.l0
        self.grid = CellGrid(sim.lo, sim.hi, self.r_list, cells_per_radius)
        g = self.grid
        self.w_start, self.w_items = bin_static(p.xt, nf, p.n_list, g.lo, g.inv_h, g.dims)
        self.d_start, self.d_items = bin_static(p.xt, p.n_list, n, g.lo, g.inv_h, g.dims)
        self.f_start = np.zeros(g.n_cells + 1, np.int64)
        self.order = np.zeros(nf, np.int64)
        self._cells = np.zeros(nf, np.int64)
        self._tmp_f = np.zeros(nf)
        self._tmp_i = np.zeros(nf, np.int64)
        self._tmp_b = np.zeros(nf, np.int8)
        self.X2 = p.xt.copy()
        self.U2 = p.ut.copy()
        self.Xref = np.zeros((d, nf))
        self.DU = np.zeros((d, nf))
        self.moved = np.zeros(nf, np.int8)
        self.outflag = np.zeros(nf, np.int8)
        self.aff = np.zeros(nf, np.int8)
        self.mlist = np.zeros(nf, np.int64)
        self.alist = np.zeros(nf, np.int64)
        self.pmin = np.zeros(n)
        self.ps = np.zeros(nf)  # pressure smoothing
        # list stride: lattice neighbours within r_list, with room for compression
        n_lat = len(lattice_offsets(self.r_list / sim.l0, d))
        self.stride = int(1.3 * n_lat) + 8
        self.nbr = np.zeros(self.n_list * self.stride, np.int32)
        self.cnt = np.zeros((3, self.n_list), np.int32)
        self.extra: list[np.ndarray] = []
        self.chunk_rows: int | None = None  #: rows per dynamically scheduled chunk (0: static; None: n_fluid / 4 threads)
        # Wall-model data (walls/terms.py). A model without engine data gets zero arrays of the
        # header's size: the compiled hooks only use them under their model code, but LLVM may
        # hoist the header's loads out of the particle loops, so they must be readable.
        self.wf = np.zeros((8, 8))
        self.wi = np.zeros((2, WI_W), np.int64)
        self.fp = np.zeros(N_FP)
        self.ip = np.zeros(N_IP, np.int64)
        self.st = np.zeros(N_ST)
        self.si = np.zeros(N_SI, np.int64)
        self.set_parameters()
        self.reset_clock()
        self.lists_valid = False

    def set_parameters(self) -> None:
        sim, case = self.sim, self.sim.case
        fp, ip = self.fp, self.ip
        ts = sim.timestep
        fp[F_CFL_L0] = ts.cfl * ts.l0
        fp[F_C] = ts.c
        fp[F_VISC_LIMIT] = ts.visc_limit
        fp[F_MAX_STEP] = ts.max_step
        fp[F_FIXED] = ts.fixed if ts.fixed is not None else 0.0
        fp[F_NU] = case.fluid.viscosity
        fp[F_RHO] = case.fluid.density
        fp[F_G:F_G + 3] = 0.0
        fp[F_G:F_G + self.d] = sim.g
        fp[F_RE_L], fp[F_RE_N], fp[F_RE_G] = sim.re_l, sim.re_n, sim.re_g
        fp[F_COEF_L], fp[F_COEF_G] = sim.lap_coef, sim.grad_coef
        fp[F_COL] = case.collision.distance * sim.l0
        fp[F_REST] = case.collision.restitution
        fp[F_FLOOR] = 0.5 * sim.l0
        fp[F_SMOOTH] = case.pressure.smoothing
        fp[F_HALF_SKIN] = 0.5 * case.neighbours.skin * sim.l0
        fp[F_VMAX] = sim.max_velocity
        fp[F_LO:F_LO + self.d] = sim.lo
        fp[F_HI:F_HI + self.d] = sim.hi
        fp[F_PRM:F_PRM + 5] = sim.pressure_model.kernel_params()
        ip[I_LAP], ip[I_GRAD], ip[I_PCODE] = sim.lap_model, sim.grad_model, sim.pressure_model.code
        ip[I_WALL] = getattr(sim.wall, "engine_code", 0)
        ip[I_INTERVAL] = case.neighbours.interval
        ip[I_NF], ip[I_NLIST], ip[I_STRIDE] = self.nf, self.n_list, self.stride
        fp[F_INV_H], fp[F_RLIST] = self.grid.inv_h, self.r_list
        ip[I_REACH] = self.grid.reach
        ip[I_WALLWALL] = int(sim.grad_model != GRAD_SUM)
        ip[I_EXTRA] = len(self.extra)
        data = getattr(sim.wall, "engine_data", None)
        if data is not None:
            self.wf, self.wi = data()

    def reset_clock(self) -> None:
        self.st[:] = 0.0
        self.st[S_DTMIN] = math.inf
        self.si[:] = 0
        self.si[J_NACT] = int(np.count_nonzero(self.p.kind[: self.nf] != OUT))

    # -- lists ----------------------------------------------------------------------------------
    def _state_buffers(self):
        p = self.p
        return (p.xt, p.ut) if self.si[J_PHASE] == 0 else (self.X2, self.U2)

    def rebuild(self, early: bool = False) -> None:
        """Re-sort the fluid by cell (every per-particle array alike) and rebuild the lists at the
        positions of the current stage (the driver does this itself, without Python, unless a
        wall model registered ``extra`` arrays or a list row outgrew the stride)."""
        p = self.p
        X, U = self._state_buffers()
        X2, U2 = (self.X2, self.U2) if X is p.xt else (p.xt, p.ut)
        while not resort(X, U, X2, U2, self.DU, self.Xref, p.kind, p.number_density, p.pressure, p.ids, self.moved,
                         self.mlist, self.nbr, self.cnt, self.fp, self.ip, self.si, self._grid(), early):
            longest = int(self.cnt[2, : self.n_list].max())
            self.stride = int(1.2 * longest) + 8
            self.ip[I_STRIDE] = self.stride
            self.nbr = np.zeros(self.n_list * self.stride, np.int32)
            self.si[J_BUILDS] -= 1
            self.si[J_EARLY] -= int(early)
        o = self.order
        for A in self.extra:
            A[..., : self.nf] = A[..., o]
        self.lists_valid = True

    def _grid(self):
        g = self.grid
        return (g.lo, g.dims, self.f_start, self.w_start, self.w_items, self.d_start, self.d_items, self.order,
                self._cells, self._tmp_f, self._tmp_i, self._tmp_b)

    @property
    def builds(self) -> int:
        return int(self.si[J_BUILDS])

    @property
    def early_builds(self) -> int:
        return int(self.si[J_EARLY])

    # -- running --------------------------------------------------------------------------------
    def advance(self, t_stop: float = math.inf, max_steps: int = 2**62, dt: float = 0.0, max_phases: int = 0) -> int:
        """Run the compiled driver until it needs Python; returns the reason (``REASONS``).
        Rebuilds are done here; the caller handles ``LEFT_DOMAIN`` (log; then call
        ``rebuild``), ``UNSTABLE``, ``STOP`` and ``PAUSE``."""
        p = self.p
        if not self.lists_valid:
            self.rebuild()
        s0 = self.si[J_STEPS]
        while True:
            left = max_steps - (self.si[J_STEPS] - s0)
            self.ip[I_EXTRA] = len(self.extra)
            # Dynamic scheduling in chunks of rows: a thread whose core is busy with another
            # process then does less of the work instead of holding the others up at the end of
            # every region. Results do not depend on it (each row is computed by one thread, the
            # reductions are max and integer sums).
            threads = numba.get_num_threads()
            chunk = self.chunk_rows if self.chunk_rows is not None else max(32, self.nf // (4 * threads))
            previous = numba.set_parallel_chunksize(chunk if threads > 1 else 0)
            try:
                reason = advance(p.xt, p.ut, self.X2, self.U2, self.Xref, p.kind, p.number_density, p.pressure,
                                 self.pmin, self.ps, self.DU, self.moved, self.outflag, self.mlist, self.aff, self.alist, p.ids,
                                 self.nbr, self.cnt, self.fp, self.ip, self.st, self.si, self.wf, self.wi, self._grid(),
                                 float(t_stop), int(left), float(dt), int(max_phases))
            finally:
                numba.set_parallel_chunksize(previous)
            if reason == REBUILD:
                early = not (self.si[J_PHASE] == 0 and self.si[J_SINCE] >= self.ip[I_INTERVAL])
                self.rebuild(early=early)
                if max_phases:
                    return REBUILD
                continue
            return reason

    @property
    def t(self) -> float:
        return float(self.st[S_T])

    @property
    def steps(self) -> int:
        return int(self.si[J_STEPS])

    @property
    def umax(self) -> float:
        return float(self.st[S_UMAX])

    def number_density(self) -> np.ndarray:
        """Number density (eq 5) of the fluid at the current positions (``[n_fluid]``, 0 for OUT);
        pressures are left as they are."""
        p = self.p
        if not self.lists_valid:
            self.rebuild()
        n_act = int(self.si[J_NACT])
        rows = np.arange(n_act, dtype=np.int64)
        X, U = self._state_buffers()
        N = np.zeros(self.n)
        P = p.pressure.copy()
        pass_density_rows(X, U, N, P, self.DU, self.moved, self.nbr, self.cnt, self.stride, rows, n_act,
                          self.fp, self.ip, self.wf, self.wi)
        return N[: self.nf]
