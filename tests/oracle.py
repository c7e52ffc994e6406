"""A serial NumPy oracle of one E-MPS step with the multi-layer particle wall (``wall.model =
"particles"``), brute force over all pairs: no lists, no cells, no compiled code.

It is the tests' specification of the step the compiled engine (``emps.stepper``) runs, written
to be read, not to be fast (O(n^2) memory and time: a few thousand particles at most). Equation
numbers are those of the E-MPS report (docs/method.md). Every constant comes from the run's
``RunParameters`` (``sim.params``); the pressure law is the model's own ``state`` (eq 12 / 18,
tested on its own in test_pressure.py), the Laplacian's coefficient ``laplacian_coefficient``
(tested in test_operators.py); nothing else of emps is used.

Arrays are ``[n, d]`` (particle-major, the opposite of the engine's ``[d, n]``) in any particle
order; ``kind`` is ``emps.particles`` FLUID / WALL / DUMMY / OUT. OUT particles take part in
nothing. Wall and dummy particles are fixed, with zero velocity.

One step (docs/method.md, "Time step"):

1. predictor at x^k (eq 10-11): u* = u + dt (nu <lap u> + g), x* = x + dt u*, with the
   Laplacian over fluid and wall particles (eq 8 or eq 17);
2. collisions at x*, Jacobi-style (every pair from the velocities u*): x** = x* + dt du,
   u** = u* + du; the fixed model (``collisions``) or the dynamic one (``dynamic_collisions``,
   from the pressures of step 3 at x* and the walls' pressures of the last step);
3. number density n at x** over fluid, wall and dummy neighbours (eq 5; ``summation``) or
   n^{k+1} = n^k + dt dn/dt (``continuity``, ``density_rate``), P = P(n) for the fluid
   (eq 12 / 18), 0 on the free surface (``free_surface``);
4. wall pressures: the carried average of the fluid pressures around each wall particle;
   optional pressure smoothing of the fluid over fluid and wall carriers;
   P_min over carriers (``min``, ``cmps``);
5. corrector at x** (eq 7 / min / eq 13): u^{k+1} = u** - dt/rho <grad P>,
   x^{k+1} = x** + dt (u^{k+1} - u**); then particle shifting, if on (``shifts``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from emps.particles import DUMMY, FLUID, OUT, WALL
from emps.physics.collision import COLLISION_MODELS
from emps.physics.density import DENSITY_MODELS
from emps.physics.operators import GRADIENT_MODELS, LAPLACIAN_MODELS, laplacian_coefficient
from emps.physics.shifting import SHIFTING_MODELS
from emps.physics.surface import SURFACE_MODELS

_GRADIENT = {cls.code: name for name, cls in GRADIENT_MODELS.items()}
_LAPLACIAN = {cls.code: name for name, cls in LAPLACIAN_MODELS.items()}
_DENSITY = {cls.code: name for name, cls in DENSITY_MODELS.items()}
_SURFACE = {cls.code: name for name, cls in SURFACE_MODELS.items()}
_COLLISION = {cls.code: name for name, cls in COLLISION_MODELS.items()}
_SHIFTING = {cls.code: name for name, cls in SHIFTING_MODELS.items()}


# -- pairs ------------------------------------------------------------------------------------------
def pairs(x: np.ndarray, rows: np.ndarray, cols: np.ndarray):
    """``(dx, r2)`` of every pair (i in rows, j in cols): ``dx[a, b] = x_j - x_i`` (m, ``[len(rows),
    len(cols), d]``) and its squared length (m^2); a particle with itself has r2 = 0."""
    dx = x[cols][None, :, :] - x[rows][:, None, :]
    return dx, np.einsum("abk,abk->ab", dx, dx)


def brute_force_pairs(x: np.ndarray, radius: float, rows=None, cols=None) -> list[np.ndarray]:
    """For each i in ``rows`` (default: all), the j in ``cols`` (default: all), j != i, with
    |x_j - x_i| < radius, ascending. OUT particles must be left out of ``cols`` by the caller."""
    n = len(x)
    rows = np.arange(n) if rows is None else np.asarray(rows)
    cols = np.arange(n) if cols is None else np.asarray(cols)
    out = []
    for a in range(0, len(rows), 256):  # blocks of rows: bounded memory
        r = rows[a:a + 256]
        r2 = sum((x[cols, k][None, :] - x[r, k][:, None]) ** 2 for k in range(x.shape[1]))
        close = (r2 < radius * radius) & (cols[None, :] != r[:, None])
        k, m = np.nonzero(close)  # row-major: by row, then by column
        out.extend(np.split(cols[m], np.searchsorted(k, np.arange(1, len(r)))))
    return out


def weight(r: np.ndarray, re: float) -> np.ndarray:
    """Eq 4: w(r) = re/r - 1 for 0 < r < re, else 0 (dimensionless)."""
    r = np.asarray(r, dtype=np.float64)
    inside = (r > 0) & (r < re)
    return np.where(inside, re / np.where(inside, r, 1.0) - 1.0, 0.0)


def _groups(kind: np.ndarray):
    """Indices of the active fluid, the wall and the dummy particles (OUT in none)."""
    return np.nonzero(kind == FLUID)[0], np.nonzero(kind == WALL)[0], np.nonzero(kind == DUMMY)[0]


# -- the operators ----------------------------------------------------------------------------------
def number_density(x: np.ndarray, kind: np.ndarray, re: float) -> np.ndarray:
    """Eq 5: n_i = sum_{j != i} w(r_ij) over every particle that is not OUT (fluid, wall and
    dummy), for the fluid particles (0 for the others)."""
    fluid = np.nonzero(kind == FLUID)[0]
    cols = np.nonzero(kind != OUT)[0]
    n = np.zeros(len(x))
    if len(fluid):
        _, r2 = pairs(x, fluid, cols)
        n[fluid] = weight(np.sqrt(r2), re).sum(axis=1)
    return n


def laplacian(x: np.ndarray, u: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """The Laplacian of u at the fluid particles (``[n, d]``, 0 elsewhere), over the fluid and wall
    neighbours within re_laplacian; walls have their own velocity (0 at rest), dummies do not count.

    - ``standard`` (eq 8): 2d / (n0 lambda0) sum_j (u_j - u_i) w(r_ij);
    - ``higher-order`` (eq 14-17): coef sum_j (u_j - u_i) re / r_ij^3;

    the coefficient is ``laplacian_coefficient`` of the model (the lattice normalisation,
    docs/method.md)."""
    d = x.shape[1]
    fluid, wall, _ = _groups(kind)
    cols = np.r_[fluid, wall]
    re = prm.re_laplacian
    model = _LAPLACIAN[prm.laplacian.code]
    coef = laplacian_coefficient(LAPLACIAN_MODELS[model].code, prm.c_laplacian, d, prm.l0)
    uc = u[cols]  # wall particles: their own velocity (0 at rest; moving walls, walls.motion)
    _, r2 = pairs(x, fluid, cols)
    r = np.sqrt(r2)
    inside = (r2 > 0) & (r < re)
    if model == "standard":
        g = weight(r, re)
    else:
        g = np.where(inside, re / np.where(inside, r, 1.0) ** 3, 0.0)
    lap = np.zeros_like(x)
    lap[fluid] = coef * np.einsum("ab,abk->ak", g, uc[None, :, :] - u[fluid][:, None, :])
    return lap


def collisions(x: np.ndarray, u: np.ndarray, kind: np.ndarray, prm):
    """Too-close particles (docs/method.md, step 2): every pair (i fluid, j not OUT) closer than
    the collision distance and approaching (v_n = (u_i - u_j) . e_ij > 0, e_ij = x_ij / r) changes
    u_i by -(1 + e) s v_n e_ij, with s = 1/2 against a fluid particle (equal masses) and 1 against
    a fixed (wall or dummy) particle, of its own velocity. Jacobi-style: every pair reads the velocities
    before the treatment. Returns (du ``[n, d]``, the fluid particles that collided, bool ``[n]``)."""
    fluid, wall, dummy = _groups(kind)
    cols = np.r_[fluid, wall, dummy]
    uc = u[cols]  # (fixed particles: their own velocity, 0 at rest)
    dx, r2 = pairs(x, fluid, cols)
    c2 = prm.collision.params().collision_distance ** 2
    close = (r2 < c2) & (r2 > 0)
    r = np.sqrt(np.where(close, r2, 1.0))
    e = dx / r[:, :, None]
    vn = np.einsum("abk,abk->ab", u[fluid][:, None, :] - uc[None, :, :], e)
    hit = close & (vn > 0)
    share = np.where(np.arange(len(cols)) < len(fluid), 0.5, 1.0)
    f = np.where(hit, (1.0 + prm.collision.params().collision_restitution) * share[None, :] * vn, 0.0)
    du = np.zeros_like(x)
    du[fluid] = -np.einsum("ab,abk->ak", f, e)
    collided = np.zeros(len(x), bool)
    collided[fluid] = hit.any(axis=1)
    return du, collided


def dynamic_collisions(x: np.ndarray, u: np.ndarray, p: np.ndarray, kind: np.ndarray, prm, dt: float):
    """The dynamic particle collision (Jandaghian et al. 2021; docs/method.md): for every pair (i
    fluid, j fluid or wall) closer than dc = ``collision_distance``, x_ij = x_i - x_j,
    chi = sqrt(dc/r - 1):

    - approaching (u_ij . x_ij < 0): du_i -= k s (u_ij . x_ij) / (r^2 + eta^2) x_ij, k = chi for
      r >= dc/2 and 1 closer, s = 1/2 (fluid j) or 1 (wall j, of its own velocity);
    - otherwise: du_i += dt/rho chi clip(lambda |P_i + P_j|, p_min, max(lambda P_max, p_min))
      / (r^2 + eta^2) x_ij, P_max the largest fluid pressure;

    eta^2 = 0.01 l0^2. Returns (du ``[n, d]``, the fluid particles changed, bool ``[n]``)."""
    fluid, wall, _ = _groups(kind)
    cols = np.r_[fluid, wall]
    uc = u[cols]  # (fixed particles: their own velocity, 0 at rest)
    dx, r2 = pairs(x, fluid, cols)  # x_j - x_i = -x_ij
    dc = prm.collision.params().collision_range
    near = (r2 < dc * dc) & (r2 > 0)
    r = np.sqrt(np.where(near, r2, 1.0))
    chi = np.sqrt(np.maximum(dc / r - 1.0, 0.0))
    den = 1.0 / (r2 + 0.01 * prm.l0 ** 2)
    uij_xij = -np.einsum("abk,abk->ab", u[fluid][:, None, :] - uc[None, :, :], dx)
    approach = near & (uij_xij < 0)
    k = np.where(r < 0.5 * dc, 1.0, chi)
    share = np.where(np.arange(len(cols)) < len(fluid), 0.5, 1.0)[None, :]
    lam, lo = prm.collision.params().collision_background, prm.collision.params().collision_background_min
    hi = max(lam * p[fluid].max(), lo) if len(fluid) else lo
    pb = chi * np.minimum(np.maximum(lam * np.abs(p[fluid][:, None] + p[cols][None, :]), lo), hi)
    repel = near & ~approach & (pb > 0)
    coef = np.where(approach, k * share * uij_xij * den, 0.0) - np.where(repel, dt / prm.density * pb * den, 0.0)
    du = np.zeros_like(x)
    du[fluid] = np.einsum("ab,abk->ak", coef, dx)  # coef x_ji = -coef x_ij
    changed = np.zeros(len(x), bool)
    changed[fluid] = (approach | repel).any(axis=1)
    return du, changed


def density_rate(x: np.ndarray, u: np.ndarray, n: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """The continuity model's dn/dt at the fluid particles (1/s, 0 elsewhere): -n_i d/n0 sum_j
    (u_j - u_i) . (x_j - x_i) / r^2 w over fluid, wall and dummy j (walls of their own velocity), plus the
    diffusion ``diffusion_coef`` sum_j w [(n_j - n_i) - h . (x_j - x_i)] over the fluid j, with
    h = ``hydrostatic_n`` (n0 rho g / K), all within re_density."""
    d = x.shape[1]
    fluid, wall, dummy = _groups(kind)
    cols = np.r_[fluid, wall, dummy]
    uc = u[cols]  # (fixed particles: their own velocity, 0 at rest)
    dx, r2 = pairs(x, fluid, cols)
    w = weight(np.sqrt(r2), prm.re_density)
    inv = np.where(w > 0, 1.0 / np.where(w > 0, r2, 1.0), 0.0)
    div = d / prm.c_density.n0 * np.einsum("ab,abk,abk->a", w * inv, uc[None, :, :] - u[fluid][:, None, :], dx)
    nf = len(fluid)
    h = np.asarray(prm.number_density.hydrostatic_n[:d])
    dif = (w[:, :nf] * ((n[fluid][None, :] - n[fluid][:, None]) - dx[:, :nf] @ h)).sum(axis=1)
    rate = np.zeros(len(x))
    rate[fluid] = -n[fluid] * div + prm.number_density.diffusion_coef * dif
    return rate


def free_surface(x: np.ndarray, n_star: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """The fluid particles on the free surface (bool ``[n]``): ``number-density``: n* < beta n0;
    ``asymmetry``: also |sum_j (x_i - x_j)/r w| > alpha F_flat n0 over fluid, wall and dummy j
    within re_density; ``none``: no particle."""
    fluid = np.nonzero(kind == FLUID)[0]
    model = _SURFACE[prm.surface.code]
    out = np.zeros(len(x), bool)
    if model == "none":
        return out
    beta_n0 = prm.pressure.params().pressure_n_surface
    low = n_star[fluid] < beta_n0
    if model == "asymmetry":
        cols = np.nonzero(kind != OUT)[0]
        dx, r2 = pairs(x, fluid, cols)
        r = np.sqrt(r2)
        w = weight(r, prm.re_density)
        f = -np.einsum("ab,abk->ak", np.where(w > 0, w / np.where(w > 0, r, 1.0), 0.0), dx)
        low &= (f ** 2).sum(axis=1) > prm.surface.f2
    out[fluid] = low
    return out


def fluid_pressure(x: np.ndarray, u: np.ndarray, n_state: np.ndarray, kind: np.ndarray, prm, dt: float):
    """(n, P) of the fluid at (x, u): n the summation (eq 5) or n^k + dt dn/dt (continuity, from the
    state ``n_state``); P = P(n) (the equation of state alone), 0 on the free surface."""
    fluid = kind == FLUID
    n_star = number_density(x, kind, prm.re_density)
    if _DENSITY[prm.number_density.code] == "continuity":
        n = np.where(fluid, n_state + dt * density_rate(x, u, n_state, kind, prm), 0.0)
    else:
        n = n_star
    p = np.zeros(len(x))
    p[fluid] = prm.pressure.state(n[fluid])
    p[free_surface(x, n_star, kind, prm)] = 0.0
    return n, p


def shifts(x: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """The Fickian shift (``shifting.model = "fickian"``) of each fluid particle at x (m, ``[n, d]``):
    -A l0^2 2d/n0 sum_j (x_j - x_i) w / r^2 over fluid, wall and dummy j within re_density
    (``prm.shifting.coef`` is A l0^2 2d/n0), 0 where n* < beta n0 (the free surface)."""
    fluid = np.nonzero(kind == FLUID)[0]
    cols = np.nonzero(kind != OUT)[0]
    dx, r2 = pairs(x, fluid, cols)
    w = weight(np.sqrt(r2), prm.re_density)
    k = np.where(w > 0, w / np.where(w > 0, r2, 1.0), 0.0)
    out = np.zeros_like(x)
    out[fluid] = -prm.shifting.coef * np.einsum("ab,abk->ak", k, dx)
    surface = w.sum(axis=1) < prm.pressure.params().pressure_n_surface
    out[fluid[surface]] = 0.0
    return out


def carried_average(x: np.ndarray, p: np.ndarray, rows: np.ndarray, cols: np.ndarray, prm):
    """The kernel average at x_i (i in rows) of the pressures of the particles ``cols`` (j != i)
    within re_gradient, each carried to x_i by the hydrostatic correction:
    ``sum_j w_ij (P_j - rho g . (x_j - x_i)) / sum_j w_ij``, with w evaluated at max(r, 0.5 l0)
    (the distance floor, ``prm.floor``). Returns (the average clipped at 0, sum_j w_ij); the
    average is 0 where no j is in reach."""
    dx, r2 = pairs(x, rows, cols)
    re = prm.re_gradient
    inside = (r2 < re * re) & (cols[None, :] != rows[:, None])
    r = np.maximum(np.sqrt(r2), prm.floor)
    w = np.where(inside, re / r - 1.0, 0.0)
    h = dx @ prm.g  # g . (x_j - x_i), m^2/s^2
    sw = w.sum(axis=1)
    sp = (w * (p[cols][None, :] - prm.density * h)).sum(axis=1)
    avg = np.where(sw > 0, sp / np.where(sw > 0, sw, 1.0), 0.0)
    return np.maximum(avg, 0.0), sw


def wall_pressure(x: np.ndarray, p: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """Pressures with the wall particles' filled in: the carried average of the FLUID pressures
    around each wall particle ("by summation of fluid particles in their neighbourhoods",
    ``carried_average``), 0 with no fluid in reach. Dummies keep 0."""
    fluid, wall, _ = _groups(kind)
    out = p.copy()
    if len(wall):
        out[wall] = carried_average(x, p, wall, fluid, prm)[0]
    return out


def smooth(x: np.ndarray, p: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """Pressure smoothing (``pressure.smoothing`` = alpha): each fluid particle's pressure becomes
    (1 - alpha) P_i + alpha <P>_i, <P>_i the carried average of the fluid AND wall pressures
    around it (all read before any is changed); unchanged with no carrier in reach."""
    fluid, wall, _ = _groups(kind)
    carriers = np.r_[fluid, wall]
    avg, sw = carried_average(x, p, fluid, carriers, prm)
    a = prm.pressure.smoothing
    out = p.copy()
    out[fluid] = np.where(sw > 0, (1.0 - a) * p[fluid] + a * avg, p[fluid])
    return out


def minimum_pressure(x: np.ndarray, p: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """P_min,i = min(P_i, min_j P_j) over the carriers j (fluid and wall) within re_gradient, for
    every carrier i (the ``min`` gradient uses the fluid's, eq 13 those of both ends)."""
    fluid, wall, _ = _groups(kind)
    carriers = np.r_[fluid, wall]
    out = p.copy()
    re2 = prm.re_gradient ** 2
    for a in range(0, len(carriers), 512):  # blocks of rows: bounded memory in 3D
        rows = carriers[a:a + 512]
        _, r2 = pairs(x, rows, carriers)
        pj = np.where(r2 < re2, p[carriers][None, :], np.inf)
        out[rows] = np.minimum(p[rows], pj.min(axis=1))
    return out


def pressure_gradient(x: np.ndarray, p: np.ndarray, pmin: np.ndarray, kind: np.ndarray, prm) -> np.ndarray:
    """<grad P>_i at the fluid particles (Pa/m, ``[n, d]``), d / n0 sum_j f_ij x_ij w(r_ij) / r_ij^2
    over the carriers j (fluid and wall) within re_gradient, n0 that of re_gradient, with

    - ``sum`` (eq 7): f_ij = P_i + P_j;
    - ``min`` (the classic form): f_ij = P_j - P_min,i;
    - ``cmps`` (eq 13): f_ij = (P_i + P_j) - (P_min,i + P_min,j)."""
    d = x.shape[1]
    fluid, wall, _ = _groups(kind)
    cols = np.r_[fluid, wall]
    model = _GRADIENT[prm.gradient.code]
    pi, pj = p[fluid][:, None], p[cols][None, :]
    if model == "sum":
        f = pi + pj
    elif model == "min":
        f = pj - pmin[fluid][:, None]
    else:
        f = (pi + pj) - (pmin[fluid][:, None] + pmin[cols][None, :])
    dx, r2 = pairs(x, fluid, cols)
    re = prm.re_gradient
    w = weight(np.sqrt(r2), re)
    inside = w > 0
    k = np.where(inside, f * w / np.where(inside, r2, 1.0), 0.0)
    grad = np.zeros_like(x)
    grad[fluid] = d / prm.c_gradient.n0 * np.einsum("ab,abk->ak", k, dx)
    return grad


def time_step(prm, umax: float) -> float:
    """The time-step rule (docs/method.md): min(cfl l0 / (c + |u|max), k_v l0^2 / nu, max_step),
    or the fixed step."""
    if prm.fixed_step > 0:
        return prm.fixed_step
    return min(prm.cfl_l0 / (prm.sound_speed + umax), prm.visc_limit, prm.max_step)


# -- the step ---------------------------------------------------------------------------------------
class Step(NamedTuple):
    """One oracle step (``[n, ...]`` arrays in the input's order)."""

    x: np.ndarray  #: x^{k+1}, m
    u: np.ndarray  #: u^{k+1}, m/s
    pressure: np.ndarray  #: P at x** (fluid after smoothing, wall carried averages), Pa
    number_density: np.ndarray  #: n at x** (fluid; 0 elsewhere)
    collided: np.ndarray  #: bool, the fluid particles whose velocity the collisions changed
    x_star: np.ndarray  #: x** (after the predictor and the collisions), m
    umax: float  #: the largest fluid speed |u^{k+1}|, m/s


def step(x: np.ndarray, u: np.ndarray, kind: np.ndarray, prm, dt: float, n_state=None, p_last=None) -> Step:
    """One E-MPS step of length dt (s) from (x, u) (module docstring: eq 10-11, collisions, eq 5,
    eq 12 / 18, the wall pressures, eq 7 / 13 and the corrector). ``n_state``: the fluid's number
    density n^k (continuity model); ``p_last``: the pressures at the start of the step (the walls'
    are the dynamic collision's). Inputs are not changed."""
    x = np.array(x, dtype=np.float64)
    u = np.array(u, dtype=np.float64)
    fluid = kind == FLUID
    f = fluid[:, None]
    # 1. predictor (eq 10-11)
    lap = laplacian(x, u, kind, prm)
    us = np.where(f, u + dt * (prm.viscosity * lap + prm.g), u)
    xs = np.where(f, x + dt * us, x)
    # 2. collisions at x*
    if _COLLISION[prm.collision.code] == "dynamic":
        _, p_star = fluid_pressure(xs, us, n_state, kind, prm, dt)
        p_star[~fluid] = p_last[~fluid]
        du, collided = dynamic_collisions(xs, us, p_star, kind, prm, dt)
    else:
        du, collided = collisions(xs, us, kind, prm)
    xs = xs + dt * du
    us = us + du
    # 3. number density and pressure at x** (eq 5 / continuity, eq 12 / 18, the free surface)
    n, p = fluid_pressure(xs, us, n_state, kind, prm, dt)
    # 4. wall pressures, smoothing, P_min
    p = wall_pressure(xs, p, kind, prm)
    if prm.pressure.smoothing > 0:
        p = smooth(xs, p, kind, prm)
    pmin = minimum_pressure(xs, p, kind, prm) if _GRADIENT[prm.gradient.code] != "sum" else np.zeros(len(x))
    # 5. corrector (eq 7 / 13)
    grad = pressure_gradient(xs, p, pmin, kind, prm)
    un = np.where(f, us - dt / prm.density * grad, us)
    xn = np.where(f, xs + dt * (un - us), xs)
    umax = float(np.sqrt((un[fluid] ** 2).sum(axis=1)).max()) if fluid.any() else 0.0
    if _SHIFTING[prm.shifting.code] == "fickian":
        dx = shifts(xn, kind, prm)
        xn = xn + dx
        if _DENSITY[prm.number_density.code] == "continuity":
            n = n + dx @ np.asarray(prm.number_density.hydrostatic_n[: x.shape[1]])
    return Step(xn, un, p, n, collided, xs, umax)


def run(x: np.ndarray, u: np.ndarray, kind: np.ndarray, prm, steps: int, umax: float = 0.0, n_state=None,
        p_last=None):
    """``steps`` oracle steps, dt by ``time_step`` from the last step's largest speed; returns
    (the last ``Step``, the time reached in s). No particle may leave the domain meanwhile.
    ``n_state``, ``p_last``: as for ``step``, at the start."""
    t = 0.0
    s = None
    for _ in range(steps):
        dt = time_step(prm, umax)
        s = step(x, u, kind, prm, dt, n_state, p_last)
        x, u, umax, n_state, p_last = s.x, s.u, s.umax, s.number_density, s.pressure
        t += dt
    return s, t


LIST_BAND = 1e-12  #: relative band about r_list left to rounding in ``check_lists_exact``


def list_segments(eng, i):
    """Row i of the padded lists: (fluid, wall, dummy) segments."""
    a = i * eng.stride
    c0, c1, c2 = (int(eng.cnt[k, i]) for k in range(3))
    row = eng.nbr[a:a + c2]
    return row[:c0], row[c0:c1], row[c1:]


def check_lists_exact(sim):
    """Every list against brute force at the build positions (fluid: ``Xref``; moving walls: their
    positions at the build, ``walls.motion``; other walls and dummies never move): the fluid rows
    list every non-OUT particle within r_list, fluid rows' fluid / wall / dummy neighbours in their
    segments; wall rows their fluid neighbours, and their wall
    neighbours when the gradient needs P_min (``min``, ``cmps``). No duplicates, no OUT particle,
    no particle beyond r_list."""
    from emps.particles import DUMMY, FLUID, OUT, WALL

    eng, p = sim.engine, sim.particles
    nf, nl = p.n_fluid, p.n_list
    x = p.x.copy()
    x[:nf] = eng.fields.xref.T
    x[eng.motion.slot] = eng.motion.xref.T
    kind = p.kind
    r = eng.r_list
    n_act = eng.n_act
    assert np.all(kind[:n_act] == FLUID) and np.all(kind[n_act:nf] == OUT)
    live = np.nonzero(kind != OUT)[0]
    rows = np.r_[np.arange(n_act), np.arange(nf, nl)]
    inner = brute_force_pairs(x, r * (1 - LIST_BAND), rows, live)
    outer = brute_force_pairs(x, r * (1 + LIST_BAND), rows, live)
    wall_wall = sim.params.gradient.code != 0
    checked = 0
    for i, lo, hi in zip(rows, inner, outer):
        segs = list_segments(eng, i)
        for seg, k in zip(segs, (FLUID, WALL, DUMMY)):
            assert np.all(kind[seg] == k), f"row {i}: wrong kind in a segment"
            if i >= nf and (k == DUMMY or (k == WALL and not wall_wall)):
                assert len(seg) == 0, f"wall row {i} lists {k}"
                continue
            got = set(seg.tolist())
            assert len(got) == len(seg), f"row {i}: duplicates"
            assert {j for j in lo.tolist() if kind[j] == k} <= got, f"row {i}: pair within r_list missed"
            assert got <= set(hi.tolist()), f"row {i}: a particle beyond r_list listed"
            checked += len(seg)
    for i in range(n_act, nf):  # OUT rows are empty
        assert eng.cnt[2, i] == 0
    return checked
