"""Forces on wall parts: the fluid's force and moment on each named part of the wall, written to
``forces.csv`` at every probe time (docs/method.md, "Forces on wall parts").

The wall is made of particles (``wall.model = "particles"``); every wall particle belongs to one
part (``emps.walls.multilayer.part_names``: the tank's faces, each box obstacle, each
``geometry.walls`` entry). The force of the fluid on a part is the reaction of the pair terms
through which the part's wall particles act on the fluid in the step:

- pressure gradient (eq 7 / min / eq 13): wall particle j accelerates fluid particle i by
  ``-(1/rho) (d/n0) f_ij (x_j - x_i) w(r_ij) / r_ij^2`` (``f_ij`` the gradient model's pair factor,
  ``physics.operators.gradient_pair``); the fluid particle's mass is ``m = rho l0^d``, so the fluid
  pushes on j with ``+m (1/rho) (d/n0) f_ij (x_j - x_i) w / r^2``;
- viscous term (eq 8 / 17): j accelerates i by ``nu c_lap g(r_ij) (u_j - u_i)`` (``g`` the
  Laplacian model's weight, ``c_lap`` its coefficient; u_j = 0 unless the part moves,
  ``walls.motion``), so the fluid drags j with ``+m nu c_lap g(r_ij) (u_i - u_j)``.

Both are summed over the fluid particles within the operator's radius of each wall particle
(gather-style: each wall particle sums over its own fluid neighbours, found here on a cell grid of
the fluid), then over the part's particles. The moment about the part's point X0 is
``sum_j (x_j - X0) x F_j`` (2D: Mz; 3D: Mx, My, Mz). The collisions of too-close particles with the
wall (an impulse, not a force of the equations) and the dummy particles (they only count in the
number density) exert no force here.

The state is the one the run holds at the output time (what a checkpoint holds): positions and
velocities x^{k+1}, u^{k+1} and the pressures P of the step (fluid and wall particles). The
neighbourhood minima P_min of the ``min`` and ``cmps`` models are taken at these positions, as the
step's ``pmin`` pass does at x** (``physics.operators.minimum_row``'s rule: min(P_i, P_j within
re_grad) over fluid and wall particles), so that a row depends on the written state only (the
stepper's own P_min array follows neither the fluid's re-sorting after the step nor a checkpoint).
Before the first step the wall particles carry no pressure yet: the row at t = 0 takes them as
the first step's wall pass makes them (``physics.carried.carried_average`` of the fluid's pressures).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from emps.neighbours.celllists import bin_static
from emps.particles import FLUID
from emps.physics.carried import carried_average
from emps.physics.kernel import in_support, weight
from emps.physics.operators import GRAD_CMPS, GRAD_SUM, gradient_pair, laplacian_weight, minimum_row
from emps.physics.pairs import offset


class ForceConstants(NamedTuple):
    """The run's constants the force sums read (SI units)."""

    re_g: float  #: m, the gradient's radius
    re_l: float  #: m, the Laplacian's radius
    grad_model: int  #: the gradient model's code
    lap_model: int  #: the Laplacian model's code
    grad_coef: float  #: the gradient's factor d / n0
    lap_coef: float  #: the Laplacian's factor
    vol: float  #: m^d, l0^d: a particle's volume
    nu: float  #: m^2/s
    rho: float  #: kg/m^3
    g0: float  #: m/s^2, gravity by component (the third 0 in 2D)
    g1: float
    g2: float
    floor: float  #: m, the distance floor of the weight


class WallParts(NamedTuple):
    """The wall parts summed: wall particles ``nf <= j < w1``, ``slot[j - nf]`` the row of their part
    (-1: not summed), ``points`` each part's moment point ``[n_parts, d]``."""

    nf: int
    w1: int
    slot: np.ndarray
    points: np.ndarray


class ForceSet:
    """The wall parts a case writes to forces.csv (``output.forces``), with their moment points;
    ``sample`` gives one row of values (without the time), in ``columns`` order."""

    def __init__(self, case, params, wall, n_fluid: int):
        d = case.case.dim
        names = list(wall.part_names)
        self.parts = case.output.force_parts(names)
        index = {n: k for k, n in enumerate(names)}
        #: column block of each part index (-1: not written)
        self.slot = np.full(len(names), -1, np.int64)
        for s, n in enumerate(self.parts):
            self.slot[index[n]] = s
        self.wall_slot = self.slot[wall.part]  #: column block of each wall particle (-1: none)
        self.points = np.array([case.output.moment_point_of(n, d) for n in self.parts], dtype=np.float64).reshape(-1, d)
        comps = ["Fx", "Fy", "Fz"][:d] + (["Mz"] if d == 2 else ["Mx", "My", "Mz"])
        self.columns = [f"{n}.{c}" for n in self.parts for c in comps]
        p = params
        self.d, self.nf = d, n_fluid
        g = [float(v) for v in p.gravity] + [0.0] * (3 - d)
        self.consts = ForceConstants(float(p.re_gradient), float(p.re_laplacian), int(p.gradient.code),
                                     int(p.laplacian.code), float(p.gradient.coef), float(p.laplacian.coef),
                                     float(p.l0) ** d, float(p.viscosity), float(p.density), g[0], g[1], g[2],
                                     float(p.floor))

    def sample(self, particles, before_first_step: bool) -> list[float]:
        """Forces (N per metre of width in 2D, N in 3D) and moments (N m / m, N m) of the parts."""
        if not self.parts:
            return []
        p = particles
        parts = WallParts(self.nf, self.nf + len(self.wall_slot), self.wall_slot, self.points)
        out = wall_forces(p.xt, p.ut, p.pressure, p.kind, parts, self.consts, before_first_step)
        return [float(v) for v in out.ravel()]


@njit(cache=True)
def _near(D, X, x0, x1, x2, r2max, first, start, items, slots, lo, h, dims, out):
    """The binned particles ``slots[items[q]]`` (only those with ``items[q] >= first``) closer than
    ``sqrt(r2max)`` (at most h) to (x0, x1, x2), into ``out``; returns how many (cell by cell, in
    the grid's order)."""
    cmin = np.empty(D, np.int64)
    cmax = np.empty(D, np.int64)
    cj = np.empty(D, np.int64)
    xc = (x0, x1, x2)
    for a in range(D):
        c = int(math.floor((xc[a] - lo[a]) / h))
        cmin[a] = max(c - 1, 0)
        cmax[a] = min(c + 1, dims[a] - 1)
        if cmin[a] > cmax[a]:  # nothing within reach
            return 0
        cj[a] = cmin[a]
    k = 0
    while True:
        cell = 0
        stride = 1
        for a in range(D):
            cell += cj[a] * stride
            stride *= dims[a]
        for q in range(start[cell], start[cell + 1]):
            if items[q] < first:
                continue
            i = slots[items[q]]
            if offset(D, X, i, x0, x1, x2)[3] < r2max:
                out[k] = i
                k += 1
        a = 0
        while a < D:
            cj[a] += 1
            if cj[a] <= cmax[a]:
                break
            cj[a] = cmin[a]
            a += 1
        if a == D:
            return k


@njit(cache=True)
def wall_forces(X, U, P, kind, parts, c, carry):
    """Force and moment of the fluid on each part (module docstring): ``[n_parts, d + (1 or 3)]``,
    rows in part-slot order (``parts``: ``WallParts``; ``c``: ``ForceConstants``; ``vol`` = l0^d, so
    that ``rho vol`` is a particle's mass); ``carry``: take the wall pressures as carried from the
    fluid (before the first step)."""
    nf, w1, slot, points = parts.nf, parts.w1, parts.slot, parts.points
    n_parts = points.shape[0]
    re_g, re_l, grad_model, lap_model, grad_coef, lap_coef = c.re_g, c.re_l, c.grad_model, c.lap_model, c.grad_coef, \
        c.lap_coef
    vol, nu, rho, floor = c.vol, c.nu, c.rho, c.floor
    D = X.shape[0]
    nm = 1 if D == 2 else 3
    out = np.zeros((n_parts, D + nm))
    # the pressure carriers, binned on a grid of cells of the larger radius: wall particles first
    # (binned index < nw), then the active fluid
    nw = w1 - nf
    slots = np.empty(nw + nf, np.int64)
    m = 0
    for r in range(nw + nf):
        i = nf + r if r < nw else r - nw
        ok = kind[i] == FLUID or i >= nf
        for a in range(D):
            ok = ok and math.isfinite(X[a, i])
        if ok:
            slots[m] = i
            m += 1
    if m == 0 or n_parts == 0:
        return out
    n_wall_binned = 0
    for q in range(m):
        n_wall_binned += 1 if slots[q] >= nf else 0
    xs = np.empty((D, m))
    for q in range(m):
        for a in range(D):
            xs[a, q] = X[a, slots[q]]
    h = max(re_g, re_l)
    lo = np.empty(D)
    dims = np.empty(D, np.int64)
    for a in range(D):
        lo[a] = xs[a].min()
        dims[a] = int((xs[a].max() - lo[a]) / h) + 1
    start, items = bin_static(xs, 0, m, lo, 1.0 / h, dims)
    re_g2, re_l2 = re_g * re_g, re_l * re_l
    g0, g1, g2 = c.g0, c.g1, c.g2
    nbr = np.empty(m, np.int64)  # fluid neighbours of one wall particle
    near = np.empty(m, np.int64)  # carriers around one particle (P_min)
    Pl = P.copy()  # the pressures the sums read (the walls' carried before the first step)
    if carry:
        for j in range(nf, w1):
            if slot[j - nf] >= 0 or grad_model != GRAD_SUM:
                k = _near(D, X, X[0, j], X[1, j], X[2, j] if D > 2 else 0.0, re_g2, n_wall_binned, start, items,
                          slots, lo, h, dims, nbr)
                Pl[j] = carried_average(D, j, X, P, nbr, 0, k, re_g, re_g2, rho, g0, g1, g2, floor)
    pmin = np.full(X.shape[1], np.nan)  # P_min, found when first needed
    for j in range(nf, w1):
        s = slot[j - nf]
        if s < 0:
            continue
        x0, x1 = X[0, j], X[1, j]
        x2 = X[2, j] if D > 2 else 0.0
        k = _near(D, X, x0, x1, x2, h * h, n_wall_binned, start, items, slots, lo, h, dims, nbr)
        if k == 0:
            continue
        if grad_model != GRAD_SUM:  # P_min of j and of its fluid neighbours within re_grad
            for q in range(-1, k):
                i = j if q < 0 else nbr[q]
                if math.isnan(pmin[i]) and (q < 0 or offset(D, X, i, x0, x1, x2)[3] < re_g2):
                    c = _near(D, X, X[0, i], X[1, i], X[2, i] if D > 2 else 0.0, re_g2, 0, start, items, slots,
                              lo, h, dims, near)
                    pmin[i] = minimum_row(D, i, X, Pl, near, 0, c, re_g2)
        pj = Pl[j]
        pmj = pmin[j] if grad_model == GRAD_CMPS else 0.0
        f0 = f1 = f2 = 0.0  # pressure: sum_i f_ij (x_j - x_i) w / r^2
        v0 = v1 = v2 = 0.0  # viscous: sum_i g(r) (u_i - u_j)
        for q in range(k):
            i = nbr[q]
            d0, d1, d2, r2 = offset(D, X, i, x0, x1, x2)  # x_i - x_j
            ir2 = 1.0 / r2
            pmi = pmin[i] if grad_model != GRAD_SUM else 0.0
            inside = in_support(r2, re_g2)
            f = gradient_pair(grad_model, Pl[i], pj, pmi if inside else 0.0, pmj) * weight(math.sqrt(ir2), re_g) * ir2
            f = f if inside else 0.0
            f0 -= f * d0
            f1 -= f * d1
            f2 -= f * d2
            gl = laplacian_weight(lap_model, r2, re_l)
            gl = gl if in_support(r2, re_l2) else 0.0
            v0 += gl * (U[0, i] - U[0, j])
            v1 += gl * (U[1, i] - U[1, j])
            if D > 2:
                v2 += gl * (U[2, i] - U[2, j])
        cp = vol * grad_coef  # m (1/rho) (d/n0)
        cv = rho * vol * nu * lap_coef  # m nu c_lap
        F0 = cp * f0 + cv * v0
        F1 = cp * f1 + cv * v1
        F2 = cp * f2 + cv * v2
        out[s, 0] += F0
        out[s, 1] += F1
        r0 = x0 - points[s, 0]
        r1 = x1 - points[s, 1]
        if D == 2:
            out[s, 2] += r0 * F1 - r1 * F0
        else:
            out[s, 2] += F2
            rz = x2 - points[s, 2]
            out[s, 3] += r1 * F2 - rz * F1
            out[s, 4] += rz * F0 - r0 * F2
            out[s, 5] += r0 * F1 - r1 * F0
    return out
