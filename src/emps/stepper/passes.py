"""The compiled passes of one E-MPS step: thin parallel loops over particles, gather-style (particle
i writes only its own entries, so results are the same on 1 or N threads), that call the row
functions of ``emps.physics`` and the wall model's per-particle terms (``emps.walls.hooks``).

One step (docs/method.md, "Time step"; the driver ``emps.stepper.driver`` runs them):

1. ``predict`` at x^k: the Laplacian of u, then u* and x* (eq 10-11) into the second buffer
   (``X2``, ``U2``); the largest move since the last list build;
2. ``density`` at x*: the number density (eq 5, or its rate by the continuity equation,
   ``emps.physics.density``), the pressure P(n) (``emps.physics.pressure``), the free surface,
   the too-close check and the fixed collision's velocity changes (Jacobi-style); ``collide``,
   the dynamic collision, with this step's pressures. The particles that collide are then moved
   and the density of every row that lists one is recomputed at x** (``density_rows``): exactly
   a density pass after the collision pass, without a second full pass;
3. ``walls``: wall-particle pressures from the fluid around them; ``smooth`` (``pressure.smoothing``);
   ``pmin``, the neighbourhood minimum of P for the ``min`` and ``cmps`` gradients;
4. ``correct`` at x**: the pressure gradient, u^{k+1} and x^{k+1} back into the first buffer,
   the largest speed, out-of-domain particles, the largest move; ``commit_density`` (continuity);
   ``shift`` (particle shifting, if on).

Every pass takes the dimension ``D`` and the wall model's code ``W`` as compile-time constants
(numba literals: the driver is specialised per (D, W), ``emps.stepper.engine.compiled``), so only
the branch of the run's dimension and the terms of its wall model are compiled. ``prm`` is the
run's ``StepParams`` (``emps.stepper.params``), read by name.

Each pass takes the step's state by name, as the records of ``emps.stepper.state``: ``f`` the
``Fields`` (the stage's positions in ``f.x`` or ``f.x2``, as each pass says), ``lists`` the
``Lists`` (``nbr[i * stride + m]``, segments ``cnt[0, i]`` (fluid), ``cnt[1, i]`` (+ walls),
``cnt[2, i]`` (+ dummies); ``emps.neighbours``), ``terms`` the wall model's ``TermData``. ``STAGES``
lists the passes once; the warm-up's callers (``emps.stepper.warmup``) are made from it.

Under each pass is its parallel loop (``_<pass>_loop``), which takes the arrays themselves, as do
the per-particle functions it calls (``_predict_one``, ``_density_one``, ...; also the GPU kernels'
bodies): numba's parallel loops lose the writes made through a named tuple's attribute, even
through a local name taken before the loop (numba issues 5872, 7135, 10338, open in numba 0.68;
``tests/stepper/test_records.py`` keeps a reproducer, so that a numba that fixes it is noticed).
A pass is an inlined call that takes its arrays out of the records: the record costs nothing, and
the loop compiles to the same code as an array argument list.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from emps.physics.carried import carried_average, smoothed_pressure
from emps.physics.collision import COLLISION_FIXED, collision_row, dynamic_collision_row
from emps.physics.density import DENSITY_CONTINUITY, density_terms_row
from emps.physics.operators import density_row, gradient_row, laplacian_row, minimum_row
from emps.physics.pairs import offset_sums
from emps.physics.pressure import state_pressure
from emps.physics.surface import SURFACE_ASYMMETRY, on_surface
from emps.walls.hooks import wall_collision, wall_constrain, wall_density, wall_gradient, wall_laplacian

# Only reassociation (vectorised sums) and contraction (FMA): results depend on rounding only,
# never on NaN/inf assumptions, and are the same on any number of threads (same code per row).
FASTMATH = {"reassoc", "nsz", "contract"}
KW = dict(cache=True, fastmath=FASTMATH, error_model="numpy")


# -- 1. predict ------------------------------------------------------------------------------------
@njit(inline="always", **KW)
def _predict_one(D, W, i, X, U, X2, U2, Xref, nbr, cnt, stride, prm, dt, wf, wi, wp):
    """u* = u + dt (nu lap u + g), x* = x + dt u* of fluid particle i (eq 10-11), then the wall
    model's constraint; returns the squared move of x* since the last list build (m^2)."""
    re = prm.re_laplacian
    a = i * stride
    s0, s1, s2 = laplacian_row(D, prm.laplacian_model, i, X, U, nbr, a, a + cnt[0, i], a + cnt[1, i], re, re * re)
    w0, w1, w2 = wall_laplacian(W, D, i, X, U, wf, wi, wp)
    coef = prm.laplacian_coef
    nu = prm.viscosity
    lap = ((s0 + w0) * coef, (s1 + w1) * coef, (s2 + w2) * coef)
    g = (prm.g0, prm.g1, prm.g2)
    for k in range(D):
        u = U[k, i] + dt * (nu * lap[k] + g[k])
        U2[k, i] = u
        X2[k, i] = X[k, i] + dt * u
    wall_constrain(W, D, i, X2, U2, i, False, wf, wi, wp)
    disp = 0.0
    for k in range(D):
        dx = X2[k, i] - Xref[k, i]
        disp += dx * dx
    return disp


@njit(parallel=True, **KW)
def _predict_loop(D, W, X, U, X2, U2, Xref, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
    """Pass 1 over the active fluid ``i < n_act``; returns the largest squared move of x* (m^2)."""
    dmax = 0.0
    for i in prange(n_act):
        dmax = max(dmax, _predict_one(D, W, i, X, U, X2, U2, Xref, nbr, cnt, stride, prm, dt, wf, wi, wp))
    return dmax


# -- 2. density, pressure, collisions --------------------------------------------------------------
@njit(inline="always", **KW)
def _density_one(D, W, i, X, U, N, P, DU, moved, nbr, cnt, stride, prm, dt, wf, wi, wp, collide):
    """The number density of fluid particle i and its pressure (``emps.physics.density``):
    ``summation``: n_i = n*_i (eq 5 plus the wall model's term) into ``N``; ``continuity``:
    the rate dn_i/dt into ``DU[D, i]`` (``N`` keeps n^k until ``commit_density``) and P from
    n^k + dt dn/dt. P_i = 0 on the free surface (``surface.model``). With ``collide`` the fixed
    collision's velocity change of i into ``DU[:D, i]`` (``moved[i]`` = 1 if it collides).
    Returns 1 if i collides."""
    re = prm.re_density
    col = prm.collision_distance
    c2 = col * col
    a = i * stride
    if prm.density_model == DENSITY_CONTINUITY:
        s, close, f2, div, dif = density_terms_row(D, i, X, U, N, nbr, a, a + cnt[0, i], a + cnt[2, i], re, re * re,
                                                   c2, prm.density_hn0, prm.density_hn1,
                                                   prm.density_hn2)
    else:
        s, close = density_row(D, i, X, nbr, a, a + cnt[2, i], re, re * re, c2)
        f2 = div = dif = 0.0
    n_star = s + wall_density(W, D, i, X, wf, wi, wp)
    if (prm.surface_model == SURFACE_ASYMMETRY and prm.density_model != DENSITY_CONTINUITY
            and n_star < prm.pressure_n_surface):
        _, f0, f1, f2_ = offset_sums(D, i, X, nbr, a, a + cnt[2, i], re, re * re, 1)  # only where n* is low
        f2 = f0 * f0 + f1 * f1 + f2_ * f2_
    if prm.density_model == DENSITY_CONTINUITY:
        rate = -N[i] * prm.density_divergence_coef * div + prm.density_diffusion_coef * dif
        DU[D, i] = rate
        n = N[i] + dt * rate
    else:
        N[i] = n_star
        n = n_star
    P[i] = 0.0 if on_surface(prm.surface_model, n_star, f2, prm) else state_pressure(n, prm.pressure_model, prm)
    if not collide:
        return 0
    hit = False
    du0 = du1 = du2 = 0.0
    if close > 0 and prm.collision_model == COLLISION_FIXED:
        du0, du1, du2, hit = collision_row(D, i, X, U, nbr, a, a + cnt[0, i], a + cnt[2, i], c2,
                                           prm.collision_restitution)
    v0, v1, v2, whit = wall_collision(W, D, i, X, U, col, prm.collision_restitution, wf, wi, wp)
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
def _density_loop(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
    """Pass 2 at x*: n, P and the fixed collision's changes of every active fluid particle;
    returns the number of particles that collide."""
    hits = 0
    for i in prange(n_act):
        hits += _density_one(D, W, i, X, U, N, P, DU, moved, nbr, cnt, stride, prm, dt, wf, wi, wp, True)
    return hits


@njit(parallel=True, **KW)
def _density_rows_loop(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp):
    """n and P (no collision) of the particles ``rows[:n_rows]``."""
    for r in prange(n_rows):
        _density_one(D, W, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, prm, dt, wf, wi, wp, False)


@njit(**KW)
def _density_rows_serial_loop(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp):
    """``density_rows`` without a parallel region (a handful of rows)."""
    for r in range(n_rows):
        _density_one(D, W, rows[r], X, U, N, P, DU, moved, nbr, cnt, stride, prm, dt, wf, wi, wp, False)


@njit(parallel=True, **KW)
def _collide_loop(D, X, U, P, DU, moved, nbr, cnt, stride, n_act, prm, dt):
    """The dynamic collision (``physics.collision.dynamic_collision_row``) at x*, after the density
    pass (it reads this step's fluid pressures, and the walls' of the last step): adds to the
    velocity changes ``DU[:D]`` and flags ``moved``; returns the number of particles moved. The
    background pressure's cap is lambda times the largest fluid pressure of the step."""
    p_max = 0.0
    for i in prange(n_act):
        p_max = max(p_max, P[i])
    hits = 0
    for i in prange(n_act):
        hits += _collide_one(D, i, X, U, P, DU, moved, nbr, cnt, stride, prm, dt, p_max)
    return hits


@njit(inline="always", **KW)
def _collide_one(D, i, X, U, P, DU, moved, nbr, cnt, stride, prm, dt, p_max):
    """The dynamic collision of fluid particle i (``collide``; ``p_max`` the step's largest fluid
    pressure): adds to ``DU[:D, i]``, flags ``moved[i]``; returns 1 if i is moved."""
    lam = prm.collision_background
    p_hi = max(lam * p_max, prm.collision_background_min)
    scale = dt / prm.density
    dc = prm.collision_range  # the DPC's range (Jandaghian et al.: l0)
    eta2 = 0.01 * prm.l0 * prm.l0
    a = i * stride
    du0, du1, du2, hit = dynamic_collision_row(D, i, X, U, P, nbr, a, a + cnt[0, i], a + cnt[1, i], dc, eta2,
                                               scale, lam, prm.collision_background_min, p_hi)
    if hit or moved[i]:
        DU[0, i] += du0
        DU[1, i] += du1
        if D > 2:
            DU[2, i] += du2
        moved[i] = 1
        return 1
    return 0


@njit(parallel=True, **KW)
def _commit_density_loop(D, N, DU, n_act, dt):
    """``continuity``: n^{k+1} = n^k + dt dn/dt of the active fluid (the rate from ``density``)."""
    for i in prange(n_act):
        N[i] += dt * DU[D, i]


# -- 3. wall pressures, smoothing, neighbourhood minimum ---------------------------------------------
@njit(parallel=True, **KW)
def _walls_loop(D, X, P, nbr, cnt, stride, prm, acc):
    """Wall-particle pressures ``nf <= i < n_list`` (``_wall_one``)."""
    for i in prange(prm.n_fluid, prm.n_list):
        _wall_one(D, i, X, P, nbr, cnt, stride, prm, acc)


@njit(inline="always", **KW)
def _wall_one(D, i, X, P, nbr, cnt, stride, prm, acc):
    """The pressure of wall particle i: the kernel average of the fluid pressures around, carried
    hydrostatically (``physics.carried.carried_average``). With moving walls ``acc`` (``[d, n_wall]``,
    m/s^2) holds each wall particle's acceleration: the fluid at the wall moves with it, so its
    pressure gradient is rho (g - a_w) and the carry uses g - a_w (empty ``acc``: walls at rest)."""
    re = prm.re_gradient
    nf = prm.n_fluid
    a = i * stride
    g0, g1, g2 = prm.g0, prm.g1, prm.g2
    if acc.shape[1] > 0:
        g0 -= acc[0, i - nf]
        g1 -= acc[1, i - nf]
        if D > 2:
            g2 -= acc[2, i - nf]
    P[i] = carried_average(D, i, X, P, nbr, a, a + cnt[0, i], re, re * re, prm.density, g0, g1, g2, prm.floor)


@njit(parallel=True, **KW)
def _smooth_loop(D, X, P, PS, nbr, cnt, stride, n_act, prm):
    """Pressure smoothing of the active fluid (after the wall pressures): new values into ``PS``
    first, so that every average reads the unsmoothed pressures."""
    re = prm.re_gradient
    re2 = re * re
    for i in prange(n_act):
        a = i * stride
        PS[i] = smoothed_pressure(D, i, X, P, nbr, a, a + cnt[1, i], re, re2, prm.density, prm.g0, prm.g1, prm.g2,
                                  prm.floor, prm.pressure_smoothing)
    for i in prange(n_act):
        P[i] = PS[i]


@njit(parallel=True, **KW)
def _pmin_loop(D, X, P, Pmin, nbr, cnt, stride, n_act, prm):
    """``Pmin[i]`` = the neighbourhood minimum of P of the active fluid and the wall rows."""
    nf, n_list = prm.n_fluid, prm.n_list
    re = prm.re_gradient
    n_rows = n_act + n_list - nf
    for r in prange(n_rows):
        i = np.int64(r) if r < n_act else np.int64(nf + r - n_act)
        Pmin[i] = minimum_row(D, i, X, P, nbr, i * stride, i * stride + cnt[1, i], re * re)


# -- 4. correct ------------------------------------------------------------------------------------
@njit(inline="always", **KW)
def _correct_one(D, W, i, X2, U2, X, U, Xref, outflag, ids, P, Pmin, nbr, cnt, stride, prm, dt, wf, wi, wp):
    """u^{k+1} = u** - dt/rho grad P, x^{k+1} = x** + dt (u^{k+1} - u**) of fluid particle i, then
    the wall model's constraint; returns (speed before the constraint, squared move since the
    last build, 1 if outside the domain)."""
    re = prm.re_gradient
    a = i * stride
    s0, s1, s2 = gradient_row(D, prm.gradient_model, i, X2, P, Pmin, nbr, a, a + cnt[1, i], re, re * re)
    w0, w1, w2 = wall_gradient(W, D, i, X2, P, Pmin, prm.gradient_model, nbr, a + cnt[0, i], a + cnt[1, i], wf, wi, wp)
    coef = prm.gradient_coef
    grad = ((s0 + w0) * coef, (s1 + w1) * coef, (s2 + w2) * coef)
    rho = prm.density
    speed2 = 0.0
    for k in range(D):
        du = -dt / rho * grad[k]
        u = U2[k, i] + du
        U[k, i] = u
        X[k, i] = X2[k, i] + dt * du
        speed2 += u * u
    # the speed is the one before the wall constraint
    wall_constrain(W, D, i, X, U, ids[i], True, wf, wi, wp)
    lo = (prm.lo0, prm.lo1, prm.lo2)
    hi = (prm.hi0, prm.hi1, prm.hi2)
    disp = 0.0
    inside = True
    for k in range(D):
        x = X[k, i]
        dx = x - Xref[k, i]
        disp += dx * dx
        if not (x >= lo[k] and x <= hi[k]):
            inside = False
    outflag[i] = 0 if inside else 1
    return math.sqrt(speed2), disp, 0 if inside else 1


@njit(parallel=True, **KW)
def _correct_loop(D, W, X2, U2, X, U, Xref, outflag, ids, P, Pmin, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
    """Pass 4 at x**: returns (largest speed m/s, number of non-finite speeds, largest squared
    move m^2, number of particles outside the domain, flagged in ``outflag``)."""
    vmax = 0.0
    bad = 0
    dmax = 0.0
    out = 0
    for i in prange(n_act):
        v, d, o = _correct_one(D, W, i, X2, U2, X, U, Xref, outflag, ids, P, Pmin, nbr, cnt, stride, prm, dt, wf, wi,
                               wp)
        vmax = max(vmax, v)
        bad += 0 if v == v else 1
        dmax = max(dmax, d)
        out += o
    return vmax, bad, dmax, out


@njit(parallel=True, **KW)
def _shift_loop(D, X, Xref, N, DU, nbr, cnt, stride, n_act, prm):
    """Particle shifting (``physics.shifting``, ``shifting.model = "fickian"``) at x^{k+1}: the shifts
    of every active fluid particle first (into ``DU[:D]``, so that all read the unshifted
    positions), then applied; with the continuity density n follows the hydrostatic gradient.
    Returns the largest squared move since the last list build (m^2)."""
    for i in prange(n_act):
        _shift_one(D, i, X, DU, nbr, cnt, stride, prm)
    dmax = 0.0
    for i in prange(n_act):
        dmax = max(dmax, _shifted_one(D, i, X, Xref, N, DU, prm))
    return dmax


@njit(inline="always", **KW)
def _shift_one(D, i, X, DU, nbr, cnt, stride, prm):
    """The shift of fluid particle i, -A l0^2 (2d/n0) grad n from the unshifted positions, into
    ``DU[:D, i]`` (0 on the free surface, which is not shifted)."""
    re = prm.re_density
    c = -prm.shifting_coef
    a = i * stride
    s, g0, g1, g2 = offset_sums(D, i, X, nbr, a, a + cnt[2, i], re, re * re, 2)
    keep = s >= prm.pressure_n_surface
    DU[0, i] = c * g0 if keep else 0.0
    DU[1, i] = c * g1 if keep else 0.0
    if D > 2:
        DU[2, i] = c * g2 if keep else 0.0


@njit(inline="always", **KW)
def _shifted_one(D, i, X, Xref, N, DU, prm):
    """Fluid particle i moved by its shift ``DU[:D, i]``; with the continuity density n follows the
    hydrostatic gradient. Returns the squared move since the last list build (m^2)."""
    h = (prm.density_hn0, prm.density_hn1, prm.density_hn2)
    dn = 0.0
    disp = 0.0
    for k in range(D):
        X[k, i] += DU[k, i]
        dn += h[k] * DU[k, i]
        dx = X[k, i] - Xref[k, i]
        disp += dx * dx
    if prm.density_model == DENSITY_CONTINUITY:
        N[i] += dn
    return disp


# -- the passes, by name (each unpacks the records for its parallel loop) -------------------------------
@njit(inline="always", **KW)
def predict(D, W, f, lists, n_act, prm, dt, terms):
    """Pass 1 at x^k (``f.x``, ``f.u``; x*, u* into ``f.x2``, ``f.u2``) over the active fluid
    ``i < n_act``; returns the largest squared move of x* since the last build (m^2)."""
    return _predict_loop(D, W, f.x, f.u, f.x2, f.u2, f.xref, lists.nbr, lists.cnt, lists.stride, n_act, prm, dt,
                         terms.f, terms.i, terms.p)


@njit(inline="always", **KW)
def density(D, W, f, lists, n_act, prm, dt, terms):
    """Pass 2 at x* (``f.x2``): n, P and the fixed collision's velocity changes of every active
    fluid particle; returns the number of particles that collide."""
    return _density_loop(D, W, f.x2, f.u2, f.n, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, n_act, prm,
                         dt, terms.f, terms.i, terms.p)


@njit(inline="always", **KW)
def density_rows(D, W, f, lists, rows, n_rows, prm, dt, terms):
    """n and P (no collision) at ``f.x2`` of the particles ``rows[:n_rows]`` (parallel)."""
    _density_rows_loop(D, W, f.x2, f.u2, f.n, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, rows, n_rows,
                       prm, dt, terms.f, terms.i, terms.p)


@njit(inline="always", **KW)
def density_rows_serial(D, W, f, lists, rows, n_rows, prm, dt, terms):
    """``density_rows`` without a parallel region (a handful of rows)."""
    _density_rows_serial_loop(D, W, f.x2, f.u2, f.n, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, rows,
                              n_rows, prm, dt, terms.f, terms.i, terms.p)


@njit(inline="always", **KW)
def collide(D, f, lists, n_act, prm, dt):
    """The dynamic collision at x* (``f.x2``), after the density pass; returns the number of
    particles moved."""
    return _collide_loop(D, f.x2, f.u2, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, n_act, prm, dt)


@njit(inline="always", **KW)
def commit_density(D, f, n_act, dt):
    """``continuity``: n^{k+1} = n^k + dt dn/dt of the active fluid."""
    _commit_density_loop(D, f.n, f.du, n_act, dt)


@njit(inline="always", **KW)
def walls(D, f, lists, prm, acc):
    """Wall-particle pressures at x** (``f.x2``); ``acc`` the moving walls' accelerations."""
    _walls_loop(D, f.x2, f.p, lists.nbr, lists.cnt, lists.stride, prm, acc)


@njit(inline="always", **KW)
def smooth(D, f, lists, n_act, prm):
    """Pressure smoothing of the active fluid at x** (``f.x2``; scratch ``f.ps``)."""
    _smooth_loop(D, f.x2, f.p, f.ps, lists.nbr, lists.cnt, lists.stride, n_act, prm)


@njit(inline="always", **KW)
def pmin(D, f, lists, n_act, prm):
    """The neighbourhood minimum of P at x** (``f.x2``) into ``f.pmin``."""
    _pmin_loop(D, f.x2, f.p, f.pmin, lists.nbr, lists.cnt, lists.stride, n_act, prm)


@njit(inline="always", **KW)
def correct(D, W, f, lists, n_act, prm, dt, terms):
    """Pass 4 at x** (``f.x2``, ``f.u2``; x^{k+1}, u^{k+1} into ``f.x``, ``f.u``): returns (largest
    speed, non-finite speeds, largest squared move, particles outside the domain)."""
    return _correct_loop(D, W, f.x2, f.u2, f.x, f.u, f.xref, f.outflag, f.ids, f.p, f.pmin, lists.nbr, lists.cnt,
                         lists.stride, n_act, prm, dt, terms.f, terms.i, terms.p)


@njit(inline="always", **KW)
def shift(D, f, lists, n_act, prm):
    """Particle shifting at x^{k+1} (``f.x``); returns the largest squared move since the build."""
    return _shift_loop(D, f.x, f.xref, f.n, f.du, lists.nbr, lists.cnt, lists.stride, n_act, prm)


#: The passes of a step, in order, once: (name, function, takes the wall model's code W). Every
#: pass takes ``D`` (and ``W``) first, then the records and numbers its own doc names; the callers
#: with D and W as compile-time constants (``emps.stepper.warmup.literal_passes``) are made from it.
STAGES = (
    ("predict", predict, True),
    ("density", density, True),
    ("density_rows", density_rows, True),
    ("density_rows_serial", density_rows_serial, True),
    ("collide", collide, False),
    ("commit_density", commit_density, False),
    ("walls", walls, False),
    ("smooth", smooth, False),
    ("pmin", pmin, False),
    ("correct", correct, True),
    ("shift", shift, False),
)
