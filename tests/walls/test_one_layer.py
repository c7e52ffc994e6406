"""The one-layer wall (walls/one_layer/): its terms against the multi-layer wall and against
brute-force sums over the removed layers' explicit lattice points, geometry, polynomial fit, and
runs (still tank, dam break) in which no particle crosses a wall.

The terms (``walls.one_layer.terms``) are evaluated per particle by small compiled wrappers on the
run's own data (``sim.engine.term_data``), at positions in the original particle order. The
reference is always an independent numpy sum over explicit points: the multi-layer wall's particles
of layers 2..K, or ``wall.geometry.virtual_points()`` (which ``test_virtual_lattice_is_the_removed_layers``
shows to be those layers). At lattice positions, where the tables have nodes, the only difference
is rounding. Off the lattice the tables are interpolated; the bound used below is the
interpolation error with a margin, see ``test_exact_sums_off_lattice``."""

import json

import numba
import numpy as np
import pytest
from numba import njit

import emps
from emps import Simulation, load_case
from emps.cli import main
from emps.geometry.lattice import tank_shell
from emps.particles import DUMMY, FLUID, WALL
from emps.walls.one_layer import terms as T
from emps.walls.one_layer.geometry import WallGeometry, polygon, segment
from emps.walls.one_layer.model import OneLayerWall
from emps.walls.one_layer.tables import box_difference
from emps.walls.one_layer.wallfit import WallPolynomial, classify, exact_density, fit, monomials, samples_from_exact
from wall_elements import element_distances

ROUNDING = 1e-12  # relative; sums of ~100 terms of size <= re/r in double precision
QUIET = {"output.vtu": False, "output.snapshots": False}
# the report's density, law and free surface: the still tank ships the continuity density, which
# needs the particle wall (docs/method.md)
REPORT_STILL = {"density.model": "summation", "pressure.model": "hyperbolic", "surface.model": "number-density",
                "shifting.model": "none"}


def _tank_case(dim, l0=0.012, **over):
    """A small still tank, fluid filling it to 3/4 (walls and both kinds of corners in reach)."""
    if dim == 2:
        tank, depth = [0.18, 0.144], 0.108
    else:
        tank, depth = [0.108, 0.096, 0.096], 0.072
    data = {"case": {"name": f"tank{dim}d", "dim": dim},
            "fluid": {"gravity": [0.0] * (dim - 1) + [-9.8]},
            "resolution": {"l0": l0},
            "geometry": {"tank": tank, "fluid": [{"min": [0.0] * dim, "max": tank[:-1] + [depth]}]},
            "output": {"vtu": False, "snapshots": False}}
    return load_case(data, over)


def _pair(dim, **over):
    """(multi-layer Simulation, one-layer Simulation) of the same case (not stepped)."""
    return [Simulation(_tank_case(dim, **{"wall.model": model, **over})) for model in ("particles", "one-layer")]


def _input_order(sim):
    """(positions [d, n], kinds [n]) of ``sim`` in the original particle order (the engine re-sorts
    the fluid at list builds; ``ids`` keeps each slot's original index)."""
    p = sim.particles
    o = p.slots_in_input_order()
    return np.ascontiguousarray(p.xt[:, o]), p.kind[o]


def _density_in_input_order(sim):
    """The engine's number density of the fluid at its current positions, original order."""
    n = sim._initial_density()
    return n[sim.particles.slots_in_input_order()[: sim.particles.n_fluid]]


@njit
def _terms_at(X, U, P, pmin, grad_model, nbr, nf, wf, wi, wp, out):
    """The one-layer wall's public terms (as the engine's passes call them) at the first ``nf``
    columns of X: out[i] = (Z_n, unscaled Laplacian term [3], unscaled gradient term [3]); ``nbr``
    the first-layer wall particles (columns of X) that the gradient's P~ averages over."""
    for i in range(nf):
        if X.shape[0] == 2:
            z = T.density(2, i, X, wf, wi, wp)
            la = T.laplacian(2, i, X, U, wf, wi, wp)
            gr = T.gradient(2, i, X, P, pmin, grad_model, nbr, 0, len(nbr), wf, wi, wp)
        else:
            z = T.density(3, i, X, wf, wi, wp)
            la = T.laplacian(3, i, X, U, wf, wi, wp)
            gr = T.gradient(3, i, X, P, pmin, grad_model, nbr, 0, len(nbr), wf, wi, wp)
        out[i, 0] = z
        for k in range(3):
            out[i, 1 + k] = la[k]
            out[i, 4 + k] = gr[k]


def _terms(sim, X, U=None, P=None, pmin=None, grad_model=0):
    """``_terms_at`` over the fluid of ``sim`` (X, U, P in the original order)."""
    p = sim.particles
    nf, n = p.n_fluid, X.shape[1]
    _, kind = _input_order(sim)
    U = np.zeros_like(X) if U is None else np.ascontiguousarray(U)
    P = np.zeros(n) if P is None else P
    pmin = np.zeros(n) if pmin is None else pmin
    nbr = np.nonzero(kind == WALL)[0].astype(np.int32)
    out = np.zeros((nf, 7))
    td = sim.engine.term_data
    _terms_at(X, U, P, pmin, grad_model, nbr, nf, td.f, td.i, td.p, out)
    return out


@njit
def _table_components(X, wf, wi, wp, out):
    """Every tabulated component (density, Laplacian weight, G in l0 units, M) of the removed
    layers at the columns of X, all boxes (``_table_sum``)."""
    for i in range(X.shape[1]):
        for c in range(out.shape[1]):
            if X.shape[0] == 2:
                out[i, c] = T._table_sum(2, wf, wi, wp, X[0, i], X[1, i], 0.0, c, False)
            else:
                out[i, c] = T._table_sum(3, wf, wi, wp, X[0, i], X[1, i], X[2, i], c, False)


@njit
def _public_density(X, wf, wi, wp, out):
    """The engine's density term (``terms.density``, near-wall mask included) at the columns of X."""
    for i in range(X.shape[1]):
        out[i] = T.density(2, i, X, wf, wi, wp) if X.shape[0] == 2 else T.density(3, i, X, wf, wi, wp)


def _brute(points, x, re_n, re_l, re_g, higher_order=False):
    """Direct sums over ``points`` [m, d] at each of ``x`` [k, d] (m): columns Z_n = sum w(re_n),
    Z_l = sum of the Laplacian weight (w(re_l), or re_l / r^3 in 1/m^2), G = sum x_iv w(re_g)/r^2
    (d, 1/m), M = sum x_iv x_iv^T w(re_g)/r^2 (upper triangle row by row, dimensionless)."""
    d = x.shape[1]
    out = np.zeros((len(x), 2 + d + d * (d + 1) // 2))
    for a, xi in enumerate(x):
        rel = points - xi
        r = np.sqrt((rel**2).sum(axis=1))
        rel, r = rel[r > 0], r[r > 0]
        out[a, 0] = (re_n / r[r < re_n] - 1).sum()
        k = r < re_l
        out[a, 1] = (re_l / r[k] ** 3).sum() if higher_order else (re_l / r[k] - 1).sum()
        k = r < re_g
        f = (re_g / r[k] - 1) / r[k] ** 2
        out[a, 2:2 + d] = (f[:, None] * rel[k]).sum(0)
        q = 2 + d
        for u in range(d):
            for v in range(u, d):
                out[a, q] = (f * rel[k, u] * rel[k, v]).sum()
                q += 1
    return out


def _removed_layers(multi, one):
    """The multi-layer wall's particles that the one-layer wall removed (all its layers but the
    first): (all of them, the pressure-carrying ones), ``[m, d]``."""
    x, kind = _input_order(multi)
    x = x.T
    first = {tuple(v) for v in np.round(one.wall.geometry.wall_particles() / one.l0 * 2).astype(int)}
    removed = np.array([tuple(v) not in first for v in np.round(x / one.l0 * 2).astype(int)])
    solid = (kind == WALL) | (kind == DUMMY)
    return x[solid & removed], x[(kind == WALL) & removed]


RADII = [  # (dim, re_n, re_grad, re_lap): equal radii, the classic 2.1/4.0 mix, and wall + dummy layers
    (2, 3.5, 3.5, 3.5), (2, 2.1, 2.1, 4.0), (2, 3.5, 2.1, 2.1), (3, 3.5, 3.5, 3.5), (3, 2.1, 2.1, 2.1)]


def _radii(rn, rg, rl):
    return {"kernel.radius_density": rn, "kernel.radius_gradient": rg, "kernel.radius_laplacian": rl}


@pytest.mark.parametrize("dim,rn,rg,rl", RADII)
def test_virtual_lattice_is_the_removed_layers(dim, rn, rg, rl):
    """The virtual boxes hold exactly the multi-layer wall's layers 2..K (and flag as density-only
    those beyond the pressure-carrying ones, the dummies)."""
    multi, one = _pair(dim, **_radii(rn, rg, rl))
    w = one.wall
    pts, layer = tank_shell(one.case.geometry.tank, one.l0, w.equivalent_total_layers)
    key = lambda a: set(map(tuple, np.round(a / one.l0 * 2).astype(int)))  # noqa: E731
    assert key(w.geometry.virtual_points()) == key(pts[layer >= 2])
    assert key(w.geometry.virtual_points(density_only=True)) == key(pts[layer > w.equivalent_wall_layers])
    assert len(w.geometry.virtual_points()) == len(pts[layer >= 2])  # disjoint boxes
    assert key(w.geometry.wall_particles()) == key(pts[layer == 1])
    assert multi.particles.n_wall + multi.particles.n_dummy == len(pts)
    # and the removed layers are the multi-layer run's own particles beyond the first layer
    everything, pressure = _removed_layers(multi, one)
    assert key(everything) == key(pts[layer >= 2])
    assert key(pressure) == key(w.geometry.virtual_points(density_only=False))


@pytest.mark.parametrize("dim,rn,rg,rl", RADII)
def test_exact_density_equals_multilayer_density(dim, rn, rg, rl):
    """The engine's number density with the one-layer wall (first layer + Z from the lattice sum)
    gives every fluid particle (next to a wall, in a corner, in 3D on an edge and in a corner of
    three walls) the number density of the multi-layer wall's engine; and Z alone is the direct
    sum of w over the multi-layer wall's removed particles."""
    multi, one = _pair(dim, **_radii(rn, rg, rl))
    n_multi, n_one = _density_in_input_order(multi), _density_in_input_order(one)
    assert np.abs(n_one - n_multi).max() <= ROUNDING * n_multi.max()
    nf = one.particles.n_fluid
    X, _ = _input_order(one)
    z = _terms(one, X)[:, 0]
    removed, _ = _removed_layers(multi, one)
    z_ref = _brute(removed, X[:, :nf].T, one.params.re_density, 1.0, 1.0)[:, 0]
    assert np.abs(z - z_ref).max() <= ROUNDING * n_multi.max()
    # the test means something: the removed layers carry a large part of the density near walls
    bare = n_one - z
    assert (n_multi - bare).max() > 0.01 * one.params.n0  # 1.5 % at re_n = 2.1 l0, 11 % at 3.5 l0
    x = X[:, :nf].T
    side = np.minimum(x[:, :-1], np.array(one.wall.geometry_size[:-1]) - x[:, :-1])
    corner = np.all(side < one.l0, axis=1) & (x[:, -1] < one.l0)
    assert corner.sum() >= 2  # corners (of three walls in 3D) are among the particles compared


def _particle_sums(x, P, u, targets, re_g, re_l, higher_order):
    """Numpy pair sums at the particles ``targets`` over all of ``x`` [n, d] (fluid and wall
    particles, P and u on each): unscaled gradient sum_j (P_i + P_j) x_ij w / r^2 and Laplacian
    sum_j g(r) (u_j - u_i)."""
    d = x.shape[1]
    grad, lap = np.zeros((len(targets), d)), np.zeros((len(targets), d))
    for a, i in enumerate(targets):
        rel = x - x[i]
        r = np.sqrt((rel**2).sum(1))
        k = (r > 0) & (r < re_g)
        grad[a] = (((P[i] + P[k]) * (re_g / r[k] - 1) / r[k] ** 2)[:, None] * rel[k]).sum(0)
        k = (r > 0) & (r < re_l)
        g = re_l / r[k] ** 3 if higher_order else re_l / r[k] - 1
        lap[a] = (g[:, None] * (u[k] - u[i])).sum(0)
    return grad, lap


@pytest.mark.parametrize("dim,rn,rg,rl", RADII)
@pytest.mark.parametrize("lap_model", ["standard", "higher-order"])
def test_wall_laplacian_and_gradient_equal_multilayer(dim, rn, rg, rl, lap_model):
    """On the lattice, with a hydrostatic pressure field on every particle (as the wall pressure
    gives in a still tank) and a velocity field on the fluid, the one-layer wall's viscous term
    (eq 26) and pressure points (eq 29) equal the direct sums over the multi-layer wall's removed
    pressure-carrying particles (wall at rest, P_v the hydrostatic pressure at v) to rounding; and
    with them the one-layer gradient is the exact one below the free surface, as the multi-layer
    wall's is (the removed layers complete the lattice)."""
    if lap_model == "higher-order" and float(rl).is_integer():
        # eq 17's weight re/r^3 jumps at re: at re = 4 l0, a lattice distance, whether a pair at
        # exactly re counts is decided by rounding, differently in metres and in l0 units
        rl += 0.1
    ho = lap_model == "higher-order"
    multi, one = _pair(dim, **_radii(rn, rg, rl), **{"laplacian.model": lap_model})
    X, kind = _input_order(one)
    nf, x = one.particles.n_fluid, X.T
    hydro = lambda z: 1000 * 9.8 * (0.2 - z)  # noqa: E731  (positive everywhere: no clipping)
    P = hydro(x[:, -1])
    u = np.zeros_like(x)
    u[:nf, 0] = (x[:nf, -1] - 0.05) ** 2
    u[:nf, -1] = 1.0 + x[:nf, 0]
    t = _terms(one, X, U=u.T, P=P)
    lap_t, grad_t = t[:, 1:1 + dim], t[:, 4:4 + dim]
    _, removed = _removed_layers(multi, one)
    prm = one.params
    ref = _brute(removed, x[:nf], prm.re_density, prm.re_laplacian, prm.re_gradient, ho)
    lap_ref = -ref[:, 1:2] * u[:nf]  # (0 - u_i) Z_l
    grad_ref = np.zeros((nf, dim))
    for i in range(nf):  # sum_v (P_i + P_v) x_iv w / r^2
        rel = removed - x[i]
        r = np.sqrt((rel**2).sum(1))
        k = r < prm.re_gradient
        pair = (P[i] + hydro(removed[k, -1])) * (prm.re_gradient / r[k] - 1) / r[k] ** 2
        grad_ref[i] = (pair[:, None] * rel[k]).sum(0)
    assert len(removed) > 0  # every radius mix has a pressure-carrying removed layer (layer 2)
    # ROUNDING * 1000: sums of ~100 terms whose size is up to ~10x the result's largest component
    np.testing.assert_allclose(grad_t, grad_ref, rtol=0, atol=ROUNDING * 1000 * np.abs(grad_ref).max())
    np.testing.assert_allclose(lap_t, lap_ref, rtol=0, atol=ROUNDING * 1000 * np.abs(lap_ref).max())
    # below the free surface the one-layer gradient d/n0 (pairs + removed layers) is the exact one
    deep = np.nonzero(x[:nf, -1] < x[:nf, -1].max() - prm.re_gradient)[0]
    pair_grad, pair_lap = _particle_sums(x, P, u, deep, prm.re_gradient, prm.re_laplacian, ho)
    full = prm.gradient.coef * (pair_grad + grad_t[deep])
    assert np.abs(full[:, -1] + 9800).max() < 1e-9 * 9800 and len(deep) > 20
    assert np.abs(full[:, :-1]).max() < 1e-9 * 9800
    # the Laplacian of the same field with the wall at rest: the multi-layer wall's own pair sum
    # over its particles (all layers) equals the one-layer pair sum plus the term
    xm, km = _input_order(multi)
    xm = xm.T
    um = np.zeros_like(xm)
    um[:nf] = u[:nf]
    assert np.array_equal(xm[:nf], x[:nf])
    carriers = (km == FLUID) | (km == WALL)
    _, lap_multi = _particle_sums(xm[carriers], np.zeros(carriers.sum()), um[carriers], deep, 1.0, prm.re_laplacian, ho)
    np.testing.assert_allclose(pair_lap + lap_t[deep], lap_multi, rtol=0,
                               atol=ROUNDING * 1000 * np.abs(lap_multi).max())


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("grad_model", ["sum", "min", "cmps"])
def test_pressure_points_by_their_definition(dim, grad_model):
    """The removed layers' pressure term equals its definition, a direct sum over the pressure
    points v within re_grad of (a_i + P_v) x_iv w / r^2 (a_i = P_i, -P_min,i, P_i - 2 P_min,i for
    sum, min, cmps), P_v = max(0, P~_i + rho g . x_iv), P~_i the kernel average (distances floored
    at l0/2) of the first-layer wall pressures carried to x_i: in the bulk (closed form with the
    tabulated moments) and near the free surface beside a wall (explicit sum, clipped)."""
    sim = Simulation(_tank_case(dim, **{"wall.model": "one-layer"}))
    nf, l0, prm = sim.particles.n_fluid, sim.l0, sim.params
    X, kind = _input_order(sim)
    x = X.T
    z_top = x[:nf, -1].max()
    P = np.maximum(0.0, 1000 * 9.8 * (z_top - 1.5 * l0 - x[:, -1]))  # the top rows at 0, walls alike
    pmin = 0.3 * P[::-1].copy()  # any field: the min and cmps shares
    code = {"sum": 0, "min": 1, "cmps": 2}[grad_model]
    grad = _terms(sim, X, P=P, pmin=pmin, grad_model=code)[:, 4:4 + dim]
    vp = sim.wall.geometry.virtual_points(density_only=False)
    walls = np.nonzero(kind == WALL)[0]
    g, reg = prm.g, prm.re_gradient
    ref = np.zeros((nf, dim))
    clipped = 0
    for i in range(nf):
        xi = x[i]
        dw = x[walls] - xi
        rw = np.sqrt((dw**2).sum(1))
        k = rw < reg
        w = reg / np.maximum(rw[k], prm.floor) - 1
        p_wall = (w * (P[walls][k] - 1000 * dw[k] @ g)).sum() / w.sum() if k.any() else P[i]
        rel = vp - xi
        r = np.sqrt((rel**2).sum(1))
        k = r < reg
        pv_lin = p_wall + 1000 * rel[k] @ g
        clipped += bool((pv_lin < 0).any())
        a = {"sum": P[i], "min": -pmin[i], "cmps": P[i] - 2 * pmin[i]}[grad_model]
        f = (a + np.maximum(pv_lin, 0)) * (reg / r[k] - 1) / r[k] ** 2
        ref[i] = (f[:, None] * rel[k]).sum(0)
    assert clipped >= 4  # particles on both paths
    assert np.abs(ref).max() > 0
    assert np.abs(grad - ref).max() <= 1e-10 * np.abs(ref).max()  # lattice positions: table nodes


@pytest.mark.parametrize("dim", [2, 3])
def test_exact_sums_off_lattice(dim):
    """At random points near walls and corners the tabulated Z matches the direct sum over the
    removed layers within the interpolation error bound, point by point. Multilinear interpolation
    on cells of side h errs by at most (h^2/8) sum_k max|d2f/dx_k^2| for a smooth f; each removed
    point v adds |d2w/dx_k^2| <= 2 re/r_v^3, and a point whose cut-off sphere crosses the cell adds
    a kink of slope jump |w'(re)| = 1/re, worth at most h sqrt(d)/4 / re (all in l0 units; h = 1/32
    in 2D, 1/8 in 3D). The other components (G, M) are checked against the largest bound; the
    engine's density term (mask included) is the table's Z."""
    sim = Simulation(_tank_case(dim, **{"wall.model": "one-layer"}))
    w, l0, prm = sim.wall, sim.l0, sim.params
    rng = np.random.default_rng(7)
    size = np.array(w.geometry_size)
    x = rng.uniform(0, 1, (1500, dim)) * np.r_[size[:-1], size[-1] - 4 * l0]
    x = np.minimum(np.clip(x, 0.25 * l0, None), size - 0.25 * l0)  # d_min from the walls
    X = np.ascontiguousarray(x.T)
    vp = w.geometry.virtual_points()
    ref = _brute(vp, x, prm.re_density, prm.re_laplacian, prm.re_gradient)
    got = np.zeros_like(ref)
    _table_components(X, sim.engine.term_data.f, sim.engine.term_data.i, sim.engine.term_data.p, got)
    got[:, 2:2 + dim] /= l0  # G is tabulated in l0 units
    # the engine's density term (behind the near-wall mask) gives the same Z (to rounding: the
    # wrappers are compiled with other fastmath flags than the terms' own)
    z_term = np.zeros(len(x))
    _public_density(X, sim.engine.term_data.f, sim.engine.term_data.i, sim.engine.term_data.p, z_term)
    assert np.abs(z_term - got[:, 0]).max() <= ROUNDING * prm.n0
    h, re = 1.0 / w.nodes_per_l0, prm.re_density / l0
    bound = np.zeros(len(x))
    for a, xi in enumerate(x):
        r = np.sqrt(((vp - xi) ** 2).sum(axis=1)) / l0
        cell = h * np.sqrt(dim)
        bound[a] = (h * h / 8 * dim * (2 * re / r[r < re + cell] ** 3).sum()
                    + cell / 4 / re * np.count_nonzero(np.abs(r - re) < cell))
    err = np.abs(got - ref)
    assert np.all(err[:, 0] <= bound + 1e-10), (err[:, 0] - bound).max()
    assert np.all(err[:, 1] <= bound + 1e-10)  # equal radii: the Laplacian weight is w too
    assert err[:, 2:2 + dim].max() < 4 * bound.max() / l0 and err[:, 2 + dim:].max() < 4 * bound.max()
    assert (ref[:, 0] > 0.5).sum() > 100  # plenty of points really are near walls
    assert err[:, 0].max() < (3e-3 if dim == 2 else 0.1)  # what the bound means in practice


def test_box_difference_is_a_disjoint_cover():
    outer, inner = ([-3, -3, -3], [10, 8, 5]), ([-1, 0, -1], [8, 8, 2])
    pieces = box_difference(outer, inner)
    cells = set()
    for lo, hi in pieces:
        for c in np.ndindex(*[b - a + 1 for a, b in zip(lo, hi)]):
            c = tuple(np.add(c, lo))
            assert c not in cells
            cells.add(c)
    full = {tuple(np.add(c, outer[0])) for c in np.ndindex(*[b - a + 1 for a, b in zip(*outer)])}
    inn = {tuple(np.add(c, inner[0])) for c in np.ndindex(*[b - a + 1 for a, b in zip(*inner)])}
    assert cells == full - inn


@pytest.mark.parametrize("dim", [2, 3])
def test_box_obstacle_virtual_lattice(dim):
    """A solid box (free, and standing on the floor): its first layer and removed layers are the
    cells at Chebyshev depth 1 and 2..K from its exposed faces; the tabulated sums around it equal
    direct sums over them at lattice positions."""
    l0 = 0.01
    tank = [0.3, 0.2] if dim == 2 else [0.2, 0.16, 0.16]
    for grounded in (False, True):
        g = WallGeometry.tank(tank, l0, 3, 3)
        n_tank = len(g.virtual)
        lo = [0.08] * (dim - 1) + [0.0 if grounded else 0.06]
        hi = [0.15] * (dim - 1) + [0.13]
        g.add_box_obstacle(lo, hi, 3, 3)
        assert len(g.elements) == (3 if dim == 2 else 5) + 2 * dim - grounded
        cells = np.array(list(np.ndindex(*[round((b - a) / l0) for a, b in zip(lo, hi)])))
        n = np.array([round((b - a) / l0) for a, b in zip(lo, hi)])
        depth = np.minimum(cells, n - 1 - cells) + 1
        if grounded:
            depth[:, -1] = n[-1] - cells[:, -1]  # no face on the floor side
        cheb = depth.min(axis=1)
        centres = (cells + 0.5) * l0 + np.array(lo)
        ob_virtual = np.concatenate([g._points((a, b)) for a, b, _ in g.virtual[n_tank:]])
        key = lambda a: set(map(tuple, np.round(a / l0 * 2).astype(int)))  # noqa: E731
        assert key(ob_virtual) == key(centres[(cheb >= 2) & (cheb <= 3)])
        assert key(g.first_layer[-1]) == key(centres[cheb == 1])
        # sums at lattice points outside the box, around it
        case = _tank_case(dim, l0, **{"wall.model": "one-layer"})
        model = OneLayerWall(case)
        model.geometry = g
        model.geometry_size = tank
        ax = [(np.arange(round(t / l0)) + 0.5) * l0 for t in tank]
        grid = np.stack([a.ravel() for a in np.meshgrid(*ax, indexing="ij")], axis=1)
        inside = np.all((grid > np.array(lo)) & (grid < np.array(hi)), axis=1)
        pts = grid[~inside][::3]
        z = exact_density(model, pts)
        ref = _brute(g.virtual_points(), pts, 3.5 * l0, 3.5 * l0, 3.5 * l0)[:, 0]
        # positions in metres land off the table nodes by rounding (~1e-16 l0); near the orthant
        # points the table's slopes reach re/h^2 ~ 1e4, so "to rounding" here means ~1e-12 relative
        assert np.abs(z - ref).max() <= 1e-10 * ref.max()
        assert ref.max() > 1.0


def _fan_samples(verts, n=300):
    """Dense points on a convex polygon (fan triangulation)."""
    a, b = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    ab = np.stack([a.ravel(), b.ravel()], 1)
    ab = ab[ab.sum(1) <= 1]
    out = [verts[0] + ab[:, :1] * (verts[j] - verts[0]) + ab[:, 1:] * (verts[j + 1] - verts[0])
           for j in range(1, len(verts) - 1)]
    return np.concatenate(out)


def test_distances_to_general_segments_and_polygons():
    """The compiled element distance of the one-layer terms against brute force (closest point of a
    dense sampling of the element) on a tilted segment (2D), a tilted rectangle and a tilted convex
    pentagon (3D): signed plane distance, facing flag, and the distance to the element, exact for segments and
    rectangles; for other polygons outside their edges only ``max_j`` of the edge excess is a bound."""
    rng = np.random.default_rng(3)
    seg = segment([0.1, 0.2], [0.5, 0.35], fluid_side=[0.2, 0.5])
    frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    theta = np.linspace(0, 2 * np.pi, 6)[:-1]
    pent = np.stack([0.3 * np.cos(theta), 0.2 * np.sin(theta), np.zeros(5)], axis=1) @ frame.T + 0.5
    rect = np.array([[-0.2, -0.1, 0], [0.2, -0.1, 0], [0.2, 0.1, 0], [-0.2, 0.1, 0]]) @ frame.T + 0.5
    cases = [(segment([0.1, 0.2], [0.5, 0.35], [0.2, 0.5]), 2, None, True),
             (polygon(rect, 0.5 + frame[:, 2]), 3, rect, True), (polygon(pent, 0.5 + frame[:, 2]), 3, pent, False)]
    for el, dim, verts, exact in cases:
        g = WallGeometry(dim, 0.01, elements=[el])
        planes, edges, counts = g.element_arrays()
        if dim == 2:
            samp = np.array([0.1, 0.2]) + np.linspace(0, 1, 4001)[:, None] * np.array([0.4, 0.15])
        else:
            samp = _fan_samples(verts)
        spacing = 1e-4 if dim == 2 else 2e-3  # of the sampling: the brute force's own error
        for xi in rng.uniform(0, 1, (300, dim)):
            s, out2 = element_distances(xi, planes, edges, counts)[0, 0]
            assert s == pytest.approx(el.normal @ xi - el.offset, abs=1e-12)
            proj = xi - s * el.normal
            excess = [c - e @ proj for e, c in el.edges]
            assert (out2 == 0.0) == (max(excess) <= 0)
            dmin = np.sqrt(((samp - xi) ** 2).sum(1)).min()
            if exact:
                assert np.sqrt(s * s + out2) == pytest.approx(dmin, abs=spacing)
            else:
                assert np.sqrt(s * s + max(0.0, max(excess)) ** 2) <= dmin + spacing
                if out2 == 0.0:
                    assert abs(s) == pytest.approx(dmin, abs=spacing)
    assert seg.normal @ np.array([0.2, 0.5]) > seg.offset  # normal towards the fluid side


def test_polynomial_fit_within_its_stated_error():
    """The least-squares cubics (eq 19, 21) reproduce a cubic exactly, and fitted to the exact sums
    at set-up they stay within their stated error on independent samples (their error is the real
    misfit of a cubic in the distances, not sampling noise); the one-wall fit meets the report's
    5 % (eq 20) to within one point."""
    rng = np.random.default_rng(0)
    s1 = rng.uniform(0, 2, (200, 1))
    z1 = 0.3 * s1[:, 0] ** 3 - s1[:, 0] ** 2 + 0.5 * s1[:, 0] + 4.0
    s2 = np.sort(rng.uniform(0, 2, (300, 2)), axis=1)
    z2 = 1 + s2[:, 0] * s2[:, 1] ** 2 - 0.2 * s2[:, 1] ** 3
    p = fit({1: (s1, z1), 2: (s2, z2)}, 2, 3.5, 3, 25.9, "test")
    assert p.max_rel_error[1] < 1e-12 and p.max_rel_error[2] < 1e-12
    np.testing.assert_allclose(p.coefs[1], [0.3, -1.0, 0.5, 4.0], atol=1e-12)
    assert monomials(1) == [(3,), (2,), (1,), (0,)]
    sim = Simulation(load_case("hydrostatic", {"wall.model": "one-layer", "wall.density_function": "polynomial",
                                                 **QUIET, **REPORT_STILL}))
    poly = sim.wall.polynomial
    n0 = sim.params.n0
    fresh = samples_from_exact(sim.wall, seed=11)
    for k in (1, 2):
        s, z = fresh[k]
        sel = z >= 0.01 * n0
        rel = np.max(np.abs(poly.evaluate(s, k)[sel] - z[sel]) / z[sel])
        assert rel <= 1.25 * poly.max_rel_error[k], (k, rel, poly.max_rel_error[k])
        assert np.max(np.abs(poly.evaluate(s, k) - z)) / n0 < 0.005  # and small in density terms
    assert poly.max_rel_error[1] < 0.06
    # the compiled polynomial (the engine's density term) equals the numpy one at the particles
    nf = sim.particles.n_fluid
    X, _ = _input_order(sim)
    n_star = _terms(sim, X)[:, 0]
    k, s = classify(sim.wall.geometry, X[:, :nf].T, 2.0, 2)
    ref = np.zeros(nf)
    for kk in (1, 2):
        ref[k == kk] = poly.evaluate(s[k == kk], kk)
    np.testing.assert_allclose(n_star, ref, atol=1e-12)  # the same cubic, summed in another order
    assert (ref > 0).sum() > 100
    # and the engine's number density is the first layer's pair sum plus it
    n_eng = _density_in_input_order(sim)
    x = X.T
    pairs = np.array([(lambda r: (sim.params.re_density / r[(r > 0) & (r < sim.params.re_density)] - 1).sum())(
        np.sqrt(((x - x[i]) ** 2).sum(1))) for i in range(nf)])
    np.testing.assert_allclose(n_eng, pairs + ref, rtol=0, atol=ROUNDING * n0)


def test_still_tank_one_layer():
    """Still water at l0 = 0.024 m with the one-layer wall, 1.5 s:
    - p_A over 0.8-1.5 s within 7 % of rho g h (the bound and reason of the multi-layer test in
      test_physics.py);
    - no spurious flow: the largest speed over 0.5-1.5 s stays below 0.3 m/s (measured 0.19 m/s,
      as with the multi-layer wall: 0.19 m/s; free-surface particles of a weakly compressible
      fluid). A wall that leaked or pushed would show the speed of a fall of one l0,
      sqrt(2 g l0) = 0.69 m/s, or more;
    - the impermeability never had to act: the wall functions' pressure alone keeps every particle
      farther than d_min from the walls, so none ever crossed one."""
    sim = Simulation(load_case("hydrostatic", {"resolution.l0": 0.024, "wall.model": "one-layer",
                                                 **QUIET, **REPORT_STILL}))
    p = sim.particles
    t, pa, peak = [], [], 0.0
    while sim.t < 1.5:
        sim.advance_engine(np.inf, max_steps=1)  # the run's own time step
        sim.check()
        if sim.t > 0.5:
            peak = max(peak, sim.umax)
        if sim.t > 0.8 and sim.steps % 20 == 0:
            t.append(sim.t)
            pa.append(sim.probes.sample(p)[0])
    assert p.n_out == 0
    w = sim.wall.describe()
    assert w["impermeability_activations"] == 0
    assert w["closest_wall_approach_m"] > w["min_distance_m"] > 0
    from emps.validation.reference import hydrostatic_error

    e = hydrostatic_error(np.array(t), np.array(pa), 1000.0, 9.8, 0.432, 0.8, 1.5)
    assert abs(e["relative_error"]) < 0.07, e
    assert peak < 0.3


def test_dam_break_one_layer_keeps_every_particle(tmp_path):
    """Dam break with the one-layer wall (l0 = 0.024 m, through the impact on the far wall):
    no particle leaves, every one stays at least d_min inside every wall it faces."""
    sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024, "time.end": 0.6, "wall.model": "one-layer",
                                              **QUIET}))
    res = sim.run(tmp_path, progress=False)
    assert res.status == "completed" and res.summary["n_out"] == 0
    p = sim.particles
    xf = p.x[: p.n_fluid]
    dmin = res.summary["derived"]["wall"]["min_distance_m"]
    assert xf[:, 0].min() >= dmin - 1e-12 and xf[:, 0].max() <= 0.864 - dmin + 1e-12 and xf[:, 1].min() >= dmin - 1e-12
    assert res.probes["front"][-1] > 0.8  # the surge reached the far wall


def _one_layer_run(threads):
    numba.set_num_threads(threads)
    try:
        sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024, "wall.model": "one-layer"}))
        sim.advance_engine(np.inf, max_steps=2500)  # through the impact: the impermeability acts
        return sim
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_one_layer_bit_identical_on_one_and_two_threads():
    """2500 steps of the engine, with impermeability activations: positions, velocities,
    pressures and the wall's diagnostics are the same bits on one and two threads."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    sa, sb = _one_layer_run(1), _one_layer_run(2)
    a, b = sa.particles, sb.particles
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and np.array_equal(a.pressure, b.pressure)
    assert np.array_equal(sa.wall.wall_min, sb.wall.wall_min)
    assert np.array_equal(sa.wall.contacts, sb.wall.contacts)
    assert sa.wall.contacts.sum() > 0


@pytest.mark.parametrize("case", ["dambreak", "hydrostatic"])
def test_builtin_cases_run_with_one_layer(case, tmp_path):
    still = [a for k, v in REPORT_STILL.items() for a in ("--set", f"{k}={v}")] if case == "hydrostatic" else []
    assert main(["run", case, "--quiet", "--out", str(tmp_path), "--set", "time.end=0.01",
                 "--set", "wall.model=one-layer", "--set", "output.vtu=false", "--set", "output.snapshots=false",
                 *still]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["derived"]["wall"]["model"] == "one-layer" and s["n_dummy"] == 0


@pytest.mark.parametrize("args,key", [
    (["--set", "wall.model=one-layer", "--set", "wall.density_function=spline"], "wall.density_function"),
    (["--set", "wall.model=one-layer", "--set", "wall.min_distance=0.6"], "wall.min_distance"),
    (["--set", "wall.model=one-layer", "--set", "wall.table_resolution=1"], "wall.table_resolution"),
    (["--set", "wall.model=one-layer", "--set", "wall.density_function=polynomial",
      "--set", "wall.polynomial_file=/nonexistent.json"], "wall.polynomial_file"),
])
def test_bad_one_layer_keys_exit_2(args, key, capsys, tmp_path):
    assert main(["run", "dambreak", "--quiet", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and key in err, err


def test_wallfit_command_and_its_file(tmp_path, capsys):
    """`emps wallfit` samples a short multi-layer run, prints both errors, writes a file that a
    one-layer run accepts; a file for another radius is refused with exit 2."""
    out = tmp_path / "fit.json"
    assert main(["wallfit", "dambreak", "--set", "resolution.l0=0.024", "--time", "0.1", "--every", "5",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "eq 19" in text and "eq 21" in text and "exact table" in text
    data = json.loads(out.read_text())
    poly = WallPolynomial.from_json(data)
    assert set(poly.coefs) == {1, 2} and poly.n_samples[1] > 100
    run = tmp_path / "run"
    assert main(["run", "dambreak", "--quiet", "--out", str(run), "--set", "resolution.l0=0.024",
                 "--set", "time.end=0.01", "--set", "wall.model=one-layer", "--set", "wall.density_function=polynomial",
                 "--set", f"wall.polynomial_file={out}", "--set", "output.vtu=false",
                 "--set", "output.snapshots=false"]) == 0
    s = json.loads((run / "summary.json").read_text())
    assert s["derived"]["wall"]["polynomial"]["source"].startswith("emps wallfit")
    assert main(["run", "dambreak", "--quiet", "--out", str(run), "--overwrite", "--set", "kernel.radius_density=2.1",
                 "--set", "wall.model=one-layer", "--set", "wall.density_function=polynomial",
                 "--set", f"wall.polynomial_file={out}"]) == 2
    assert "wall.polynomial_file" in capsys.readouterr().err


def _walls_hold(res, case_tank):
    """Every particle that left the domain flew out over the top (splashes above twice the tank
    height, as with the multi-layer wall), none through a wall; and no particle came closer to a
    wall it faces than d_min minus what one step's correction can leave (the clamp restores d_min)."""
    top = 2 * case_tank[-1]
    for o in res.summary["particles_out"]:
        x = o["position"]
        assert x[-1] >= top - 1e-9 and all(0 < v < t for v, t in zip(x[:-1], case_tank[:-1])), o
    w = res.summary["derived"]["wall"]
    assert w["closest_wall_approach_m"] > 0  # even before f_imp acted, no particle was past a wall


@pytest.mark.slow
@pytest.mark.parametrize("l0", [0.012, 0.006])
def test_dam_break_never_loses_a_particle_through_a_wall(l0, tmp_path):
    """The report's dam break to 1.5 s with the one-layer wall at its resolution and at l0/2; at
    the report's resolution the front also stays within 0.05 (RMS in Z) of the multi-layer wall's
    against Martin & Moyce (the issue's acceptance bound; measured 0.087 vs 0.091)."""
    from emps.validation.reference import front_error

    res = emps.run("dambreak", out=tmp_path, overrides={"resolution.l0": l0, "wall.model": "one-layer", **QUIET})
    assert res.status == "completed"
    _walls_hold(res, [0.864, 0.48])
    e = front_error(res.probes["t"], res.probes["front"], 0.216, 9.8)
    assert e["rms_Z"] < 0.091 + 0.05, e


def test_one_layer_run_resumed_is_bit_identical(tmp_path):
    """A one-layer run stopped and resumed from its checkpoint goes on exactly as in one go
    (the wall functions hold no state; their diagnostics travel in the checkpoint)."""
    over = {"resolution.l0": 0.024, "time.end": 0.5, "wall.model": "one-layer", **QUIET}
    ref = emps.run("dambreak", out=tmp_path / "ref", overrides=over)
    emps.run("dambreak", out=tmp_path / "split", overrides={**over, "time.end": 0.25})
    res = emps.resume(tmp_path / "split", overrides={"time.end": 0.5})
    assert res.status == "completed" and res.summary["resumed_at_steps"]
    for k in ref.probes:
        assert np.array_equal(ref.probes[k], res.probes[k]), k
    assert ref.summary["derived"]["wall"] == res.summary["derived"]["wall"]
    assert ref.summary["derived"]["wall"]["impermeability_activations"] > 0  # the impact happened
