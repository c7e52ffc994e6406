"""The report's one-layer wall (``wall.model = "one-layer"``, section II "Computation time", eq 19-29).

Only the first layer of wall particles is kept: fixed ``WALL`` particles, with zero velocity, whose
pressure is the kernel average of the fluid pressures around them with the hydrostatic correction
(``operators.wall_pressure``, the same formula as the multi-layer wall). The layers behind it are
removed; their effect on a fluid particle ``i`` is restored from its position by exact sums over
their virtual lattice (``walls.lattice``), evaluated in compiled code at every step:

- number density (eq 19-21): ``n_i += Z_n(x_i)``, the sum of ``w(r; re_n)`` over the removed
  layers, exact (tabulated) or, with ``wall.density_function = "polynomial"``, the report's
  cubic polynomials of the distances to the one, two (or three, in 3D) nearest walls (eq 19, 21),
  fitted by least squares (``walls.wallfit``);
- viscosity (eq 26): ``<lap u>_i += 2d/(n0 lambda0) (u_wall - u_i) Z_l(x_i)``, ``u_wall = 0``,
  ``Z_l`` the sum of the Laplacian pair weight (eq 8 or eq 17) over the removed layers;
- pressure gradient (eq 27-29): the removed layers are "pressure points" whose pressure comes from
  the first-layer wall particles: ``P_v = P~_i + rho g . (x_v - x_i)``, where ``P~_i`` is the
  kernel average over the wall particles ``w`` near ``i`` of ``P_w + rho g . (x_i - x_w)`` (their
  pressure carried hydrostatically to ``x_i``). The pair sum of eq 7 over them is then exact in
  closed form: ``d/n0 [(a_i + P~_i) G(x_i) + rho M(x_i) g]`` with ``G``, ``M`` the tabulated
  moments and ``a_i`` the gradient model's share of particle i (``P_i``, ``-P_min,i``,
  ``P_i - 2 P_min,i`` for sum, min, cmps). Where this would give some point within reach a
  negative pressure (near the free surface beside a wall) the sum runs explicitly over the points,
  each ``P_v`` clipped at 0 as the multi-layer wall clips its own. The report's factor
  ``(1 + w1 + w2 + w3)`` of eq 29 is what this sum is relative to the first layer's own terms;
- impermeability (``f_imp`` of eq 27): a fluid particle closer than ``d_min`` to a wall element
  it faces is put back at ``d_min`` and ``(1 + e)`` of its velocity towards the wall is reversed
  (``e = collision.restitution``), after the predictor and after the corrector. ``d_min`` defaults
  to half the collision distance: the wall is a mirror, and a particle may come as close to it as
  the collision treatment lets it come to its own mirror image. A particle of the initial lattice
  sits at ``l0/2 > d_min``; a still tank does not trigger it (tested at l0 = 0.024 m over 1.5 s).

Reasoning and measurements: docs/method.md ("Walls", "one-layer").

Per-particle buffers (fluid only, ``[n_fluid]``): ``near`` (1 when a virtual box is in reach),
``wall_min`` (the smallest signed distance, within l0, to a facing wall element seen at the end of
any step before the impermeability acted, m; inf if never within l0), ``contacts`` (how many times
it acted).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from ..geometry import cells
from ..operators import FROM_WALL, carried_sums
from ..particles import FLUID
from .geometry import WallGeometry, element_distance, plane_distance
from .lattice import (COMP_DENSITY, COMP_G, COMP_LAPLACIAN, LAP_HIGHER, LAP_STANDARD, box_sums, default_nodes_per_l0,
                      n_components, orthant_table)
from .particles import layers_needed

NO_WALL_TERMS, ONE_LAYER = 0, 1

#: entries of ``WallTerms.prm``
(P_L0, P_LAPCOEF, P_LAPSCALE, P_GRADCOEF, P_RHO, P_REG, P_FLOOR, P_DMIN, P_REST, P_BAND, P_POLY) = range(11)
N_PRM = 11

WallTerms = namedtuple("WallTerms", ["code", "boxes", "dens_only", "table", "tab", "planes", "edges", "counts",
                                     "prm", "poly_exp", "poly_coef", "vals", "near", "wall_min", "contacts"])
WallTerms.__doc__ = """Everything the compiled step needs of a wall model (one argument, same types for
every model, so one compiled ``predict``/``correct`` serves all). ``code`` selects the terms."""


def null_terms(dim: int) -> WallTerms:
    """Terms of a wall model without wall functions (the multi-layer ``particles`` wall)."""
    nc = n_components(dim)
    return WallTerms(NO_WALL_TERMS, np.zeros((0, 2, dim)), np.zeros(0, np.int64), np.zeros((0, nc)), np.zeros(6),
                     np.zeros((0, dim + 1)), np.zeros((0, 1, dim + 1)), np.zeros(0, np.int64), np.zeros(N_PRM),
                     np.zeros((0, 3), np.int64), np.zeros((3, 20)), np.zeros((0, nc)), np.zeros(0, np.int8),
                     np.zeros(0), np.zeros(0, np.int64))


# -- compiled terms ----------------------------------------------------------------------------------
# The parallel kernels take plain arrays: numba (0.68 here) silently drops writes made
# through the fields of a namedtuple inside a prange body; the serial hooks unpack ``WallTerms``.
@njit(inline="always", cache=True)
def _poly_density(x, i, planes, edges, counts, prm, poly_exp, poly_coef):
    """Eq 19 / 21 (and the three-wall cubic in 3D): the fitted polynomial of the sorted distances
    (in l0) to the walls within the band; 0 away from walls, never negative."""
    d = x.shape[1]
    l0 = prm[P_L0]
    band = prm[P_BAND]
    s = np.full(3, np.inf)
    k = 0
    for e in range(planes.shape[0]):
        se, out2 = element_distance(x, i, planes, edges, counts, e)
        se = max(se / l0, 0.0)
        if out2 == 0.0 and se < band:
            pos = 0  # insert into the sorted list of the 3 smallest
            while pos < 3 and s[pos] <= se:
                pos += 1
            for q in range(2, pos, -1):
                s[q] = s[q - 1]
            if pos < 3:
                s[pos] = se
            k += 1
    if k > d:
        k = d
    v = 0.0
    if k > 0:
        for t in range(poly_exp.shape[0]):
            c = poly_coef[k - 1, t]
            if c != 0.0:
                m = 1.0
                for q in range(k):
                    for _ in range(poly_exp[t, q]):
                        m *= s[q]
                v += c * m
    return max(v, 0.0)


@njit(inline="always", cache=True)
def _particle_sums(x, i, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp, poly_coef,
                   c0, c1, vals, near):
    """``vals[i, c0:c1]`` = the removed layers' sums at ``x[i]`` (physical units), ``near[i]`` = 1
    when any virtual box is within reach."""
    d = x.shape[1]
    l0 = prm[P_L0]
    for c in range(c0, c1):
        vals[i, c] = 0.0
    near[i] = 0
    if box_sums(x, i, boxes, dens_only, table, tab, l0, c0, c1, vals[i]):
        near[i] = 1
    if c0 <= COMP_LAPLACIAN and COMP_LAPLACIAN < c1:
        vals[i, COMP_LAPLACIAN] *= prm[P_LAPSCALE]
    if c1 > COMP_G:
        for k in range(d):
            vals[i, COMP_G + k] /= l0
    if c0 == COMP_DENSITY and prm[P_POLY] != 0.0:
        vals[i, COMP_DENSITY] = _poly_density(x, i, planes, edges, counts, prm, poly_exp, poly_coef)


@njit(parallel=True, cache=True)
def wall_laplacian_kernel(x, u, kind, nf, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp,
                          poly_coef, vals, near, lap):
    """Eq 26 with a wall at rest: ``lap_i += 2d/(n0 lambda0) (0 - u_i) Z_l(x_i)``."""
    d = x.shape[1]
    coef = prm[P_LAPCOEF]
    for i in prange(nf):
        if kind[i] != FLUID:
            continue
        _particle_sums(x, i, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp, poly_coef,
                       COMP_LAPLACIAN, COMP_LAPLACIAN + 1, vals, near)
        if near[i] != 0:
            z = vals[i, COMP_LAPLACIAN]
            for k in range(d):
                lap[i, k] -= coef * z * u[i, k]


@njit(parallel=True, cache=True)
def wall_density_kernel(x, kind, nf, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp, poly_coef,
                        vals, near, n_star):
    """Eq 19-21: ``n*_i += Z_n(x_i)``; keeps every sum at x* in ``vals`` for the gradient."""
    for i in prange(nf):
        if kind[i] != FLUID:
            continue
        _particle_sums(x, i, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp, poly_coef,
                       0, vals.shape[1], vals, near)
        n_star[i] += vals[i, COMP_DENSITY]


@njit(inline="always", cache=True)
def _box_range(x, i, boxes, b, k, reach, l0):
    """Index range ``[m0, m1]`` of box b's lattice points along axis k within ``reach`` of x[i]."""
    lo = boxes[b, 0, k]
    n = int(round((boxes[b, 1, k] - lo) / l0))
    m0 = max(0, int(math.ceil((x[i, k] - reach - lo) / l0 - 0.5)))
    m1 = min(n - 1, int(math.floor((x[i, k] + reach - lo) / l0 - 0.5)))
    return m0, m1


@njit(inline="always", cache=True)
def _lowest_point_pressure(x, i, boxes, dens_only, g, rho, p_wall, reach, l0):
    """Lowest ``P~ + rho g . (x_v - x_i)`` over the pressure points within the reach cube of i."""
    d = x.shape[1]
    low = np.inf
    for b in range(boxes.shape[0]):
        if dens_only[b]:
            continue
        v = 0.0
        empty = False
        for k in range(d):
            m0, m1 = _box_range(x, i, boxes, b, k, reach, l0)
            if m1 < m0:
                empty = True
                break
            m = m0 if g[k] > 0.0 else m1
            v += g[k] * (boxes[b, 0, k] + (m + 0.5) * l0 - x[i, k])
        if not empty:
            low = min(low, p_wall + rho * v)
    return low


@njit(parallel=True, cache=True)
def add_wall_gradient_kernel(x, kind, p, pmin, nbr_off, nbr, g, grad_model, nf, boxes, dens_only, prm, vals, near,
                             grad):
    """Eq 29 with exact pressure points: ``grad_i += d/n0 [(a_i + P~_i) G + rho M g]``. Where the
    hydrostatic extrapolation would give some pressure point within reach a negative pressure (near
    the free surface, beside a wall), the sum runs explicitly over the points, each pressure
    clipped at 0 as the multi-layer wall clips its own."""
    d = x.shape[1]
    rho = prm[P_RHO]
    re = prm[P_REG]
    re2 = re * re
    floor = prm[P_FLOOR]
    coef = prm[P_GRADCOEF]
    l0 = prm[P_L0]
    for i in prange(nf):
        if kind[i] != FLUID or near[i] == 0:
            continue
        sw, sp = carried_sums(x, kind, p, nbr_off, nbr, i, re, rho, g, floor, FROM_WALL)
        p_wall = sp / sw if sw > 0.0 else p[i]
        if grad_model == 0:
            a = p[i]
        elif grad_model == 1:
            a = -pmin[i]
        else:
            a = p[i] - 2.0 * pmin[i]
        if _lowest_point_pressure(x, i, boxes, dens_only, g, rho, p_wall, re, l0) >= 0.0:
            base = a + p_wall
            for k in range(d):
                mg = 0.0
                for l in range(d):
                    lo = min(k, l)
                    hi = max(k, l)
                    mg += vals[i, COMP_G + d + lo * d - (lo * (lo - 1)) // 2 + (hi - lo)] * g[l]
                grad[i, k] += coef * (base * vals[i, COMP_G + k] + rho * mg)
        else:
            acc = np.zeros(d)
            rel = np.zeros(3)
            for b in range(boxes.shape[0]):
                if dens_only[b]:
                    continue
                m0 = np.zeros(3, np.int64)
                m1 = np.zeros(3, np.int64)
                for k in range(d):
                    m0[k], m1[k] = _box_range(x, i, boxes, b, k, re, l0)
                if d == 2:
                    m0[2] = 0
                    m1[2] = 0
                for ma in range(m0[0], m1[0] + 1):
                    for mb in range(m0[1], m1[1] + 1):
                        for mc in range(m0[2], m1[2] + 1):
                            mm = (ma, mb, mc)
                            r2 = 0.0
                            h = 0.0
                            for k in range(d):
                                rel[k] = boxes[b, 0, k] + (mm[k] + 0.5) * l0 - x[i, k]
                                r2 += rel[k] * rel[k]
                                h += g[k] * rel[k]
                            if r2 < re2 and r2 > 0.0:
                                pv = max(p_wall + rho * h, 0.0)
                                f = (a + pv) * (re / math.sqrt(r2) - 1.0) / r2
                                for k in range(d):
                                    acc[k] += f * rel[k]
            for k in range(d):
                grad[i, k] += coef * acc[k]


@njit(parallel=True, cache=True)
def impermeability_kernel(x, u, kind, nf, planes, edges, counts, prm, record, wall_min, contacts):
    """``f_imp``: a fluid particle facing a wall element closer than ``d_min`` goes back to
    ``d_min`` and reverses ``(1 + e)`` of its velocity towards the wall. With ``record``, the
    closest approach before the correction goes into ``wall_min`` and activations into ``contacts``."""
    d = x.shape[1]
    dmin = prm[P_DMIN]
    band = prm[P_L0]
    rest = prm[P_REST]
    for i in prange(nf):
        if kind[i] != FLUID:
            continue
        closest = np.inf
        for e in range(planes.shape[0]):
            if abs(plane_distance(x, i, planes, e)) >= band:  # cheap rejection: farther than l0
                continue
            s, out2 = element_distance(x, i, planes, edges, counts, e)
            if out2 > 0.0:
                continue
            if s < closest:
                closest = s
            if s < dmin:
                un = 0.0
                for k in range(d):
                    x[i, k] += (dmin - s) * planes[e, k]
                    un += u[i, k] * planes[e, k]
                if un < 0.0:
                    for k in range(d):
                        u[i, k] -= (1.0 + rest) * un * planes[e, k]
                if record:
                    contacts[i] += 1
        if record and closest < wall_min[i]:
            wall_min[i] = closest


@njit(cache=True)
def wall_predict(x, u, kind, nf, wt, lap):
    """Hook of ``stepper.predict`` before the velocity update: removed layers' viscous term (eq 26)."""
    wall_laplacian_kernel(x, u, kind, nf, wt.boxes, wt.dens_only, wt.table, wt.tab, wt.planes, wt.edges, wt.counts,
                          wt.prm, wt.poly_exp, wt.poly_coef, wt.vals, wt.near, lap)


@njit(cache=True)
def wall_density(x, kind, nf, wt, n_star):
    """Hook of ``stepper.correct`` after the number density: ``n*_i += Z_n`` (eq 19-21), and the
    removed layers' other sums at x* for the gradient hook."""
    wall_density_kernel(x, kind, nf, wt.boxes, wt.dens_only, wt.table, wt.tab, wt.planes, wt.edges, wt.counts,
                        wt.prm, wt.poly_exp, wt.poly_coef, wt.vals, wt.near, n_star)


@njit(cache=True)
def add_wall_gradient(x, kind, p, pmin, nbr_off, nbr, g, grad_model, nf, wt, grad):
    """Hook of ``stepper.correct`` after the pressure gradient: the pressure points (eq 27-29)."""
    add_wall_gradient_kernel(x, kind, p, pmin, nbr_off, nbr, g, grad_model, nf, wt.boxes, wt.dens_only, wt.prm, wt.vals,
                             wt.near, grad)


@njit(cache=True)
def impermeability(x, u, kind, nf, wt, record):
    """Hook after each position update: ``f_imp`` (see ``impermeability_kernel``)."""
    impermeability_kernel(x, u, kind, nf, wt.planes, wt.edges, wt.counts, wt.prm, record, wt.wall_min, wt.contacts)


def add_virtual_density(x, kind, nf, wt, out) -> None:
    """``out += Z_n`` at the current positions (initial number density output); no-op without terms."""
    if wt.code == ONE_LAYER:
        wall_density(x, kind, nf, wt, out)


# -- the model ---------------------------------------------------------------------------------------
class OneLayerWall:
    """One layer of wall particles on the tank's walls, the removed layers as wall functions."""

    name = "one-layer"

    def __init__(self, case):
        k = case.kernel
        self.case = case
        self.l0 = case.resolution.l0
        self.dim = case.case.dim
        # the multi-layer wall this one stands for (walls.particles: same derivation)
        self.equivalent_wall_layers = layers_needed(max(k.radius_gradient, k.radius_laplacian))
        self.equivalent_total_layers = max(self.equivalent_wall_layers, layers_needed(k.radius_density))
        if case.wall.layers is not None:
            self.equivalent_total_layers = case.wall.layers
            self.equivalent_wall_layers = min(self.equivalent_wall_layers, self.equivalent_total_layers)
        self.total_layers = 1  # particles actually built: the domain bounds follow them
        self.geometry = WallGeometry.tank(case.geometry.tank, self.l0, self.equivalent_wall_layers,
                                          self.equivalent_total_layers)
        from .obstacles import obstacle_boxes

        for box in obstacle_boxes(case):  # geometry.obstacles (walls/obstacles.py)
            self.geometry.add_box_obstacle(box.lo, box.hi, self.equivalent_wall_layers, self.equivalent_total_layers,
                                           box.exposed)
        self.nodes_per_l0 = case.wall.table_resolution or default_nodes_per_l0(self.dim)
        self.density_function = case.wall.density_function
        self.min_distance = (case.wall.min_distance if case.wall.min_distance is not None
                             else 0.5 * case.collision.distance) * self.l0
        self.polynomial = None
        n = [cells(t, self.l0) for t in case.geometry.tank]
        self.geometry_size = [v * self.l0 for v in n]  #: m, the tank as re-meshed at l0
        self.geometry_top = self.geometry_size[-1]  #: m, top of the tank walls

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """(first-layer wall positions, no dummies), ``[m, d]`` in m."""
        return self.geometry.wall_particles(), np.zeros((0, self.dim))

    def table(self):
        k = self.case.kernel
        lap = LAP_STANDARD if self.case.laplacian.model == "standard" else LAP_HIGHER
        return orthant_table(self.dim, k.radius_density, k.radius_laplacian, k.radius_gradient, lap, self.nodes_per_l0)

    def _table_terms(self) -> dict:
        """The arrays of the removed layers' sums that need no simulation constants."""
        table, tab = self.table()
        boxes, dens_only = self.geometry.box_arrays()
        planes, edges, counts = self.geometry.element_arrays()
        prm = np.zeros(N_PRM)
        prm[P_L0] = self.l0
        prm[P_BAND] = self.case.kernel.radius_density - 1.5
        return {"table": table, "tab": tab, "boxes": boxes, "dens_only": dens_only, "planes": planes,
                "edges": edges, "counts": counts, "prm": prm}

    def stepper_terms(self, sim) -> WallTerms:
        """The compiled step's wall data for the simulation ``sim`` (its constants and particles)."""
        case, l0, d = self.case, self.l0, self.dim
        nf = sim.particles.n_fluid
        t = self._table_terms()
        table, tab, boxes, dens_only = t["table"], t["tab"], t["boxes"], t["dens_only"]
        planes, edges, counts, prm = t["planes"], t["edges"], t["counts"], t["prm"]
        prm[P_LAPCOEF] = sim.lap_coef
        prm[P_LAPSCALE] = 1.0 if case.laplacian.model == "standard" else 1.0 / l0**2
        prm[P_GRADCOEF] = sim.grad_coef
        prm[P_RHO] = case.fluid.density
        prm[P_REG] = sim.re_g
        prm[P_FLOOR] = 0.5 * l0
        prm[P_DMIN] = self.min_distance
        prm[P_REST] = case.collision.restitution
        poly_exp = np.zeros((0, 3), np.int64)
        poly_coef = np.zeros((3, 20))
        if self.density_function == "polynomial":
            from .wallfit import exponent_table, polynomial_for

            self.polynomial = polynomial_for(self)
            poly_exp = exponent_table(d)
            poly_coef = self.polynomial.coef_array(d)
            prm[P_POLY] = 1.0
        nc = n_components(d)
        self._terms = WallTerms(ONE_LAYER, boxes, dens_only, table, tab, planes, edges, counts, prm, poly_exp, poly_coef,
                         np.zeros((nf, nc)), np.zeros(nf, np.int8), np.full(nf, np.inf), np.zeros(nf, np.int64))
        return self._terms

    # -- the fast engine (walls/terms.py, code 1) ----------------------------------------------------
    engine_code = 1

    def engine_data(self) -> tuple[np.ndarray, np.ndarray]:
        """``(wf, wi)`` for the engine's terms (layout: ``walls.terms``), built once from the
        reference step's data (``stepper_terms`` first). The diagnostics ``wall_min`` and
        ``contacts`` of ``self._terms`` are replaced by views into them (same layout: by original
        particle index), so that summaries and checkpoints read the engine's values."""
        if getattr(self, "_engine", None) is not None:
            return self._engine
        from . import terms as T

        t = self._terms
        d = self.dim
        nf = len(t.wall_min)
        nc = t.table.shape[1]
        nb, ne = len(t.boxes), len(t.planes)
        m = t.edges.shape[1]
        nt = len(t.poly_exp)
        rows = [len(t.table)]
        for size in (nb, ne, ne * m, 1, -(-T.N_E // T.PER_ROW), -(-60 // T.PER_ROW), -(-nf // nc)):
            rows.append(rows[-1] + size)
        r_box, r_plane, r_edge, r_tab, r_prm, r_poly, r_wmin, r_end = rows
        wf = np.zeros((r_end, nc))
        wf[: len(t.table)] = t.table
        wf[r_box:r_box + nb, :d] = t.boxes[:, 0, :]
        wf[r_box:r_box + nb, d:2 * d] = t.boxes[:, 1, :]
        wf[r_plane:r_plane + ne, : d + 1] = t.planes
        wf[r_edge:r_edge + ne * m, : d + 1] = t.edges.reshape(ne * m, d + 1)
        wf[r_tab, : len(t.tab)] = t.tab
        prm = t.prm
        e = np.zeros(T.N_E)
        e[T.E_L0], e[T.E_INV_L0], e[T.E_LAPSCALE] = prm[P_L0], 1.0 / prm[P_L0], prm[P_LAPSCALE]
        e[T.E_RHO], e[T.E_REG], e[T.E_FLOOR], e[T.E_DMIN] = prm[P_RHO], prm[P_REG], prm[P_FLOOR], prm[P_DMIN]
        e[T.E_REST], e[T.E_BAND], e[T.E_POLY] = prm[P_REST], prm[P_BAND], prm[P_POLY]
        g = np.asarray(self.case.fluid.gravity, dtype=np.float64)
        e[T.E_G0:T.E_G0 + d] = g
        e[T.E_REACH] = t.tab[4] * self.l0  # lattice.TAB_REMAX
        for k, v in enumerate(e):  # T.PER_ROW entries per row
            wf[r_prm + k // T.PER_ROW, k % T.PER_ROW] = v
        for k, v in enumerate(t.poly_coef.reshape(-1)[:60]):  # [3, 20] row by row
            wf[r_poly + k // T.PER_ROW, k % T.PER_ROW] = v
        wall_min = wf[r_wmin:r_end].reshape(-1)[:nf]
        wall_min[:] = t.wall_min
        n_rows = 1 + max(nb, ne, nt, 1)
        wi = np.zeros((n_rows + -(-nf // T.WI_W), T.WI_W), np.int64)
        h = wi[0]
        h[T.H_NB], h[T.H_NE], h[T.H_M], h[T.H_NT] = nb, ne, m, nt
        h[T.H_RBOX], h[T.H_RPLANE], h[T.H_REDGE], h[T.H_RTAB] = r_box, r_plane, r_edge, r_tab
        h[T.H_RPRM], h[T.H_RPOLY], h[T.H_RWMIN], h[T.H_RCONT], h[T.H_NC] = r_prm, r_poly, r_wmin, n_rows, nc
        wi[1:1 + nb, 0] = t.dens_only
        wi[1:1 + ne, 1] = t.counts
        if nt:
            wi[1:1 + nt, 2:5] = t.poly_exp
        contacts = wi[n_rows:].reshape(-1)[:nf]
        contacts[:] = t.contacts
        mask, m_lo, m_h = self._near_wall_mask(t, e[T.E_REACH])
        r_mask = len(wi)
        wi = np.concatenate([wi, np.zeros((-(-mask.size // T.WI_W), T.WI_W), np.int64)])
        wi[r_mask:].reshape(-1)[: mask.size] = mask.reshape(-1)
        contacts = wi[n_rows:n_rows + -(-nf // T.WI_W)].reshape(-1)[:nf]
        h = wi[0]
        h[T.H_RMASK] = r_mask
        h[T.H_MD0:T.H_MD0 + d] = mask.shape
        h[T.H_MD0 + d:T.H_MD2 + 1] = 1
        for k, v in ((T.E_MLO0, m_lo[0]), (T.E_MLO1, m_lo[1]), (T.E_MLO2, m_lo[2] if d > 2 else 0.0),
                     (T.E_MINV, 1.0 / m_h)):
            wf[r_prm + k // T.PER_ROW, k % T.PER_ROW] = v
        self._terms = t._replace(wall_min=wall_min, contacts=contacts)
        self._engine = (wf, wi)
        return self._engine

    def _near_wall_mask(self, t, reach):
        """The engine's near-wall mask (``walls.terms``, ``MASK_*``): a grid of cells of l0 (2D) or
        2 l0 (3D) over the walls; a cell gets a bit when some point of it could pass the exact test
        of a term: within ``reach`` (cube) of a virtual box (any / pressure-carrying), or within l0
        of an element's plane while facing it (``f_imp``). Conservative: one cell of margin around
        each region; the terms themselves still make the exact tests. Returns (mask [d dims],
        lower corner [3] m, cell size m)."""
        from scipy.optimize import linprog

        from . import terms as T

        d, l0 = self.dim, self.l0
        hc = l0 if d == 2 else 2.0 * l0
        regions = []  # (lo [d], hi [d], bits)
        for b in range(len(t.boxes)):
            bits = T.MASK_ANY_BOX | (0 if t.dens_only[b] else T.MASK_PRESSURE_BOX)
            regions.append((t.boxes[b, 0] - reach, t.boxes[b, 1] + reach, bits))
        band = l0
        for e in range(len(t.planes)):
            n, o = t.planes[e, :d], t.planes[e, d]
            a_ub = [n, -n] + [-t.edges[e, j, :d] for j in range(t.counts[e])]
            b_ub = [o + band, -(o - band)] + [-t.edges[e, j, d] for j in range(t.counts[e])]
            lo, hi = np.full(d, -np.inf), np.full(d, np.inf)
            for k in range(d):  # the bounding box of {x : |n.x - o| <= l0, facing}: 2 d linear programs
                c = np.zeros(d)
                c[k] = 1.0
                for sign, out in ((1.0, lo), (-1.0, hi)):
                    r = linprog(sign * c, A_ub=np.array(a_ub), b_ub=np.array(b_ub), bounds=[(None, None)] * d,
                                method="highs")
                    if r.status == 0:
                        out[k] = r.x[k]
            regions.append((lo, hi, T.MASK_ELEMENT))
        finite = [(lo, hi) for lo, hi, _ in regions if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))]
        if not finite:
            return np.zeros((1,) * d, np.int64), np.zeros(3), hc
        g_lo = np.min([lo for lo, _ in finite], axis=0) - 2 * hc
        g_hi = np.max([hi for _, hi in finite], axis=0) + 2 * hc
        dims = np.maximum(1, np.ceil((g_hi - g_lo) / hc).astype(np.int64))
        mask = np.zeros(dims, np.int64)
        for lo, hi, bits in regions:
            lo = np.where(np.isfinite(lo), lo, g_lo)
            hi = np.where(np.isfinite(hi), hi, g_hi)
            i0 = np.clip(np.floor((lo - g_lo) / hc).astype(np.int64) - 1, 0, dims - 1)
            i1 = np.clip(np.floor((hi - g_lo) / hc).astype(np.int64) + 1, 0, dims - 1)
            mask[tuple(slice(a, b + 1) for a, b in zip(i0, i1))] |= bits
        m_lo = np.zeros(3)
        m_lo[:d] = g_lo
        return mask, m_lo, hc

    def describe(self) -> dict:
        out = {"model": self.name, "wall_layers": 1, "dummy_layers": 0,
               "equivalent_wall_layers": self.equivalent_wall_layers,
               "equivalent_total_layers": self.equivalent_total_layers,
               "density_function": self.density_function, "table_nodes_per_l0": self.nodes_per_l0,
               "min_distance_m": self.min_distance, "wall_elements": len(self.geometry.elements),
               "virtual_boxes": len(self.geometry.virtual)}
        if self.polynomial is not None:
            out["polynomial"] = self.polynomial.describe()
        t = getattr(self, "_terms", None)
        if t is not None and len(t.wall_min):
            closest = float(t.wall_min.min())
            out["closest_wall_approach_m"] = closest if math.isfinite(closest) else None
            out["impermeability_activations"] = int(t.contacts.sum())
            out["particles_stopped_by_impermeability"] = int(np.count_nonzero(t.contacts))
        return out

