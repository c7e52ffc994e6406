"""Test support for the one-layer wall: the production distance of points to its elements
(``walls.one_layer.terms._element_distance``) on plain ``planes, edges, counts`` arrays
(``WallGeometry.element_arrays``), packed the way ``OneLayerWall.pack`` packs them; and the removed
layers' number density by direct summation over their explicit points (``removed_density``)."""

import numba
import numpy as np
from scipy.spatial import cKDTree

from emps.walls.one_layer import terms as T


def pack_elements(planes: np.ndarray, edges: np.ndarray, counts: np.ndarray):
    """``(wf, wi)`` holding only the element rows that ``_element_distance`` reads."""
    ne, m = edges.shape[0], edges.shape[1]
    cols = planes.shape[1]
    wf = np.zeros((ne + ne * m, cols))
    wf[:ne] = planes
    wf[ne:] = edges.reshape(ne * m, cols)
    wi = np.zeros((1 + ne, T.WI_W), np.int64)
    wi[0, T.H_NE], wi[0, T.H_M], wi[0, T.H_RPLANE], wi[0, T.H_REDGE] = ne, m, 0, ne
    wi[1:, 1] = counts
    return wf, wi


@numba.njit
def _distances(D, X, wf, wi, ne, out):
    for i in range(X.shape[1]):
        x2 = X[2, i] if D > 2 else 0.0
        for e in range(ne):
            if D == 2:
                s, o2 = T._element_distance(2, wf, wi, e, X[0, i], X[1, i], 0.0)
            else:
                s, o2 = T._element_distance(3, wf, wi, e, X[0, i], X[1, i], x2)
            out[i, e, 0] = s
            out[i, e, 1] = o2


def element_distances(x: np.ndarray, planes, edges, counts) -> np.ndarray:
    """``[m, n_elements, 2]``: (signed plane distance m, squared distance of the projection outside
    the element's edges m^2) of the points ``x`` ``[m, d]``."""
    wf, wi = pack_elements(np.asarray(planes, float), np.asarray(edges, float), np.asarray(counts, np.int64))
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    out = np.empty((len(x), len(planes), 2))
    _distances(x.shape[1], np.ascontiguousarray(x.T), wf, wi, len(planes), out)
    return out


def removed_density(sim, x):
    """Numpy: Z_n at points x [m, d], the direct sum of w over the removed layers' explicit points,
    and the bound on the table's interpolation error there (test_one_layer.py,
    ``test_exact_sums_off_lattice``: (h^2/8) d sum_v 2 re/r_v^3 over the points near the cut-off
    plus a kink term h sqrt(d)/4 / re per point whose cut-off sphere crosses the cell, l0 units)."""
    vp = sim.wall.geometry.virtual_points()
    l0, d = sim.l0, sim.params.dim
    re = sim.params.re_density / l0
    h = 1.0 / sim.wall.nodes_per_l0
    cell = h * np.sqrt(d)
    tree = cKDTree(vp / l0)
    z, bound = np.zeros(len(x)), np.zeros(len(x))
    for a, xi in enumerate(x / l0):
        v = vp[tree.query_ball_point(xi, re + cell)] / l0
        r = np.sqrt(((v - xi) ** 2).sum(1))
        z[a] = (re / r[r < re] - 1).sum()
        bound[a] = h * h / 8 * d * (2 * re / r**3).sum() + cell / 4 / re * np.count_nonzero(np.abs(r - re) < cell)
    return z, bound


def input_order(sim):
    """(positions [n, d], kinds [n]) in the original particle order."""
    p = sim.particles
    o = p.slots_in_input_order()
    return p.x[o], p.kind[o]


def engine_density(sim):
    """The engine's number density of the fluid at the current positions, original order."""
    n = sim._initial_density()
    return n[sim.particles.slots_in_input_order()[: sim.particles.n_fluid]]
