"""The report's one-layer wall (``wall.model = "one-layer"``, section II "Computation time", eq 19-29).

Only the first layer of wall particles is kept: fixed ``WALL`` particles, with zero velocity, whose
pressure is the kernel average of the fluid pressures around them with the hydrostatic correction
(``physics.carried.carried_average``, the same formula as the multi-layer wall). The layers behind it are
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

The compiled terms are in ``walls.one_layer.terms`` (``emps.walls.hooks``); this module builds
their data. Diagnostics per fluid particle (by original index): ``wall_min`` (the smallest signed
distance, within l0, to a facing wall element seen at the end of any step before the impermeability
acted, m; inf if never within l0) and ``contacts`` (how many times it acted).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from emps.geometry.lattice import cells
from emps.physics.operators import LAP_HIGHER, LAP_STANDARD
from emps.walls.multilayer import layers_needed
from emps.walls.one_layer import terms as T
from emps.walls.one_layer.geometry import WallGeometry
from emps.walls.one_layer.tables import default_nodes_per_l0, orthant_table

WallData = namedtuple("WallData", ["boxes", "dens_only", "table", "tab", "planes", "edges", "counts", "wp",
                                   "poly_exp", "poly_coef"])
WallData.__doc__ = """The one-layer wall's geometry and tables in plain arrays, before they are packed
into the terms' ``(wf, wi)``, and its constants ``wp`` (``OneLayerParams``; the tables' reach and
the near-wall mask are filled in by ``OneLayerWall.pack``)."""


# -- the model ---------------------------------------------------------------------------------------
class OneLayerWall:
    """One layer of wall particles on the tank's walls, the removed layers as wall functions."""

    name = "one-layer"

    def __init__(self, case):
        k = case.kernel
        self.case = case
        self.l0 = case.resolution.l0
        self.dim = case.case.dim
        # the multi-layer wall this one stands for (walls.multilayer: same derivation)
        self.equivalent_wall_layers = layers_needed(max(k.radius_gradient, k.radius_laplacian))
        self.equivalent_total_layers = max(self.equivalent_wall_layers, layers_needed(k.radius_density))
        if case.wall.layers is not None:
            self.equivalent_total_layers = case.wall.layers
            self.equivalent_wall_layers = min(self.equivalent_wall_layers, self.equivalent_total_layers)
        self.total_layers = 1  # particles actually built: the domain bounds follow them
        self.geometry = WallGeometry.tank(case.geometry.tank, self.l0, self.equivalent_wall_layers,
                                          self.equivalent_total_layers)
        from emps.geometry.obstacles import obstacle_boxes

        for box in obstacle_boxes(case):  # geometry.obstacles (geometry/obstacles.py)
            self.geometry.add_box_obstacle(box.lo, box.hi, self.equivalent_wall_layers, self.equivalent_total_layers,
                                           box.exposed)
        self.nodes_per_l0 = case.wall.table_resolution or default_nodes_per_l0(self.dim)
        self.density_function = case.wall.density_function
        self.min_distance = (case.wall.min_distance if case.wall.min_distance is not None
                             else 0.5 * case.collision.contact_distance) * self.l0
        self.polynomial = None
        self.wall_min = np.zeros(0)  #: m, closest approach per fluid particle (views into the terms' data)
        self.contacts = np.zeros(0, np.int64)  #: impermeability activations per fluid particle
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
        """The arrays of the removed layers' sums that need no run constants."""
        table, tab = self.table()
        boxes, dens_only = self.geometry.box_arrays()
        planes, edges, counts = self.geometry.element_arrays()
        return {"table": table, "tab": tab, "boxes": boxes, "dens_only": dens_only, "planes": planes,
                "edges": edges, "counts": counts}

    def wall_data(self, params, exact: bool = False) -> WallData:
        """Geometry, tables and constants of the terms for a run with ``RunParameters`` ``params``
        (``exact``: the exact table even where the case asks for the report's polynomials;
        ``params`` None: only the removed layers' sums are wanted, the run's constants stay 0)."""
        case, l0, d = self.case, self.l0, self.dim
        t = self._table_terms()
        g = [float(v) for v in case.fluid.gravity] + [0.0] * (3 - d)
        wp = T.OneLayerParams(
            l0=float(l0), inv_l0=float(1.0 / l0),
            lap_scale=float(1.0 if case.laplacian.model == "standard" else 1.0 / l0**2),
            density=float(params.density) if params is not None else 0.0,
            re_gradient=float(params.re_gradient) if params is not None else 0.0,
            floor=float(params.floor) if params is not None else 0.0, min_distance=float(self.min_distance),
            restitution=float(params.collision.params().collision_restitution) if params is not None else 0.0,
            band=float(case.kernel.radius_density - 1.5), polynomial=0.0, g0=g[0], g1=g[1], g2=g[2], reach=0.0,
            mask_lo0=0.0, mask_lo1=0.0, mask_lo2=0.0, mask_inv=0.0)
        poly_exp = np.zeros((0, 3), np.int64)
        poly_coef = np.zeros((3, 20))
        if self.density_function == "polynomial" and not exact:
            from emps.walls.one_layer.wallfit import exponent_table, polynomial_for

            self.polynomial = polynomial_for(self)
            poly_exp = exponent_table(d)
            poly_coef = self.polynomial.coef_array(d)
            wp = wp._replace(polynomial=1.0)
        return WallData(t["boxes"], t["dens_only"], t["table"], t["tab"], t["planes"], t["edges"], t["counts"], wp,
                        poly_exp, poly_coef)

    # -- the terms (walls/one_layer/terms.py) ---------------------------------------------------------
    code = 1
    terms = T

    def engine_data(self, params, n_fluid: int):
        """``(wf, wi, wp)`` for the terms (layout: ``walls.one_layer.terms``; ``wp`` their
        ``OneLayerParams``). The diagnostics ``wall_min`` and ``contacts`` of the model become views
        into ``wf`` / ``wi`` (by original particle index), so that summaries and checkpoints read the
        values the terms write."""
        wf, wi, wp, self.wall_min, self.contacts = self.pack(self.wall_data(params), n_fluid)
        return wf, wi, wp

    def pack(self, t: WallData, n_fluid: int):
        """``(wf, wi, wp, wall_min view, contacts view)`` of the data ``t`` for ``n_fluid`` particles."""
        d = self.dim
        nf = n_fluid
        nc = t.table.shape[1]
        nb, ne = len(t.boxes), len(t.planes)
        m = t.edges.shape[1]
        nt = len(t.poly_exp)
        rows = [len(t.table)]
        for size in (nb, ne, ne * m, 1, -(-60 // T.PER_ROW), -(-nf // nc)):
            rows.append(rows[-1] + size)
        r_box, r_plane, r_edge, r_tab, r_poly, r_wmin, r_end = rows
        wf = np.zeros((r_end, nc))
        wf[: len(t.table)] = t.table
        wf[r_box:r_box + nb, :d] = t.boxes[:, 0, :]
        wf[r_box:r_box + nb, d:2 * d] = t.boxes[:, 1, :]
        wf[r_plane:r_plane + ne, : d + 1] = t.planes
        wf[r_edge:r_edge + ne * m, : d + 1] = t.edges.reshape(ne * m, d + 1)
        wf[r_tab, : len(t.tab)] = t.tab
        reach = t.tab[4] * self.l0  # lattice.TAB_REMAX
        for k, v in enumerate(t.poly_coef.reshape(-1)[:60]):  # [3, 20] row by row
            wf[r_poly + k // T.PER_ROW, k % T.PER_ROW] = v
        wf[r_wmin:r_end] = np.inf
        n_rows = 1 + max(nb, ne, nt, 1)
        wi = np.zeros((n_rows + -(-nf // T.WI_W), T.WI_W), np.int64)
        h = wi[0]
        h[T.H_NB], h[T.H_NE], h[T.H_M], h[T.H_NT] = nb, ne, m, nt
        h[T.H_RBOX], h[T.H_RPLANE], h[T.H_REDGE], h[T.H_RTAB] = r_box, r_plane, r_edge, r_tab
        h[T.H_RPOLY], h[T.H_RWMIN], h[T.H_RCONT], h[T.H_NC] = r_poly, r_wmin, n_rows, nc
        wi[1:1 + nb, 0] = t.dens_only
        wi[1:1 + ne, 1] = t.counts
        if nt:
            wi[1:1 + nt, 2:5] = t.poly_exp
        mask, m_lo, m_h = self._near_wall_mask(t, reach)
        r_mask = len(wi)
        wi = np.concatenate([wi, np.zeros((-(-mask.size // T.WI_W), T.WI_W), np.int64)])
        wi[r_mask:].reshape(-1)[: mask.size] = mask.reshape(-1)
        contacts = wi[n_rows:n_rows + -(-nf // T.WI_W)].reshape(-1)[:nf]
        h = wi[0]
        h[T.H_RMASK] = r_mask
        h[T.H_MD0:T.H_MD0 + d] = mask.shape
        h[T.H_MD0 + d:T.H_MD2 + 1] = 1
        wp = t.wp._replace(reach=float(reach), mask_lo0=float(m_lo[0]), mask_lo1=float(m_lo[1]),
                           mask_lo2=float(m_lo[2] if d > 2 else 0.0), mask_inv=float(1.0 / m_h))
        return wf, wi, wp, wf[r_wmin:r_end].reshape(-1)[:nf], contacts

    def _near_wall_mask(self, t, reach):
        """The engine's near-wall mask (``walls.terms``, ``MASK_*``): a grid of cells of l0 (2D) or
        2 l0 (3D) over the walls; a cell gets a bit when some point of it could pass the exact test
        of a term: within ``reach`` (cube) of a virtual box (any / pressure-carrying), or within l0
        of an element's plane while facing it (``f_imp``). Conservative: one cell of margin around
        each region; the terms themselves still make the exact tests. Returns (mask [d dims],
        lower corner [3] m, cell size m)."""
        from scipy.optimize import linprog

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
        if len(self.wall_min):
            closest = float(self.wall_min.min())
            out["closest_wall_approach_m"] = closest if math.isfinite(closest) else None
            out["impermeability_activations"] = int(self.contacts.sum())
            out["particles_stopped_by_impermeability"] = int(np.count_nonzero(self.contacts))
        return out

