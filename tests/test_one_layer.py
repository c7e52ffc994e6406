"""The one-layer wall (walls/one_layer.py): exact wall functions against the multi-layer wall,
geometry, polynomial fit, and short runs (still tank, dam break) in which no particle crosses a wall.

The exact sums are compared with the multi-layer wall of the same case at the lattice positions,
where the tables have nodes: there the only difference is rounding. Off the lattice the tables
are interpolated; the bound used below is the measured interpolation error with a margin, see
``test_exact_sums_off_lattice``."""

import json

import numba
import numpy as np
import pytest

import emps
from emps import Simulation, load_case
from emps.cli import main
from emps.case.geometry import tank_shell
from emps.physics.operators import laplacian, pressure_gradient
from emps.particles import FLUID
from emps.walls.one_layer.geometry import WallGeometry, element_distance, polygon, segment
from emps.walls.one_layer.lattice import box_difference, direct_sums
from emps.walls.one_layer.model import add_wall_gradient, wall_density, wall_predict
from emps.walls.one_layer.wallfit import WallPolynomial, exact_density, fit, monomials, samples_from_exact

ROUNDING = 1e-12  # relative; sums of ~100 terms of size <= re/r in double precision
QUIET = {"output.vtu": False, "output.snapshots": False}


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
    """(multi-layer Simulation, one-layer Simulation) of the same case, lists built; both on the
    reference step (the fast engine would re-sort the multi-layer fluid by cell)."""
    sims = []
    for model in ("particles", "one-layer"):
        sim = Simulation(_tank_case(dim, **{"wall.model": model, **over}), engine=False)
        sim.neighbours.build(sim.particles.x, sim.particles.kind)
        sims.append(sim)
    return sims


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


@pytest.mark.parametrize("dim,rn,rg,rl", RADII)
def test_exact_density_equals_multilayer_density(dim, rn, rg, rl):
    """Z from the lattice sum + the one layer give every fluid particle (next to a wall, in a corner,
    in 3D on an edge and in a corner of three walls) the number density of the multi-layer wall."""
    multi, one = _pair(dim, **_radii(rn, rg, rl))
    n_multi, n_one = multi._initial_density(), one._initial_density()
    assert np.abs(n_one - n_multi).max() <= ROUNDING * n_multi.max()
    # the test means something: the removed layers carry a large part of the density near walls
    nf = one.particles.n_fluid
    bare = n_one - one.wall_terms.vals[:nf, 0]
    assert (n_multi - bare).max() > 0.01 * one.c_n.n0  # 1.5 % at re_n = 2.1 l0, 11 % at 3.5 l0
    x = one.particles.x[:nf]
    corner = np.all(np.minimum(x[:, :-1], np.array(one.wall.geometry_size[:-1]) - x[:, :-1]) < one.l0, axis=1) & (x[:, -1] < one.l0)
    assert corner.sum() >= 2  # corners (of three walls in 3D) are among the particles compared


@pytest.mark.parametrize("dim,rn,rg,rl", RADII)
@pytest.mark.parametrize("lap_model", ["standard", "higher-order"])
def test_wall_laplacian_and_gradient_equal_multilayer(dim, rn, rg, rl, lap_model):
    """On the lattice, with a hydrostatic pressure field on every particle (as the wall pressure
    gives in a still tank), the removed layers' viscous term (eq 26) and pressure points (eq 29)
    give the multi-layer wall's Laplacian and pressure gradient to rounding."""
    if lap_model == "higher-order" and float(rl).is_integer():
        # eq 17's weight re/r^3 jumps at re: at re = 4 l0, a lattice distance, whether a pair at
        # exactly re counts is decided by rounding, differently in metres and in l0 units
        rl += 0.1
    out = []
    for sim in _pair(dim, **_radii(rn, rg, rl), **{"laplacian.model": lap_model}):
        p, nl, nf = sim.particles, sim.neighbours, sim.particles.n_fluid
        P = 1000 * 9.8 * (0.2 - p.x[:, -1])
        grad, pmin = np.zeros((nf, dim)), np.zeros(p.n_total)
        u = np.zeros_like(p.x)
        u[:nf, 0] = (p.x[:nf, -1] - 0.05) ** 2
        u[:nf, -1] = 1.0 + p.x[:nf, 0]
        lap = np.zeros((nf, dim))
        pressure_gradient(p.x, p.kind, P, pmin, nl.nbr_off, nl.nbr, sim.re_g, sim.grad_coef, 0, nf, grad)
        laplacian(p.x, p.kind, u, nl.nbr_off, nl.nbr, sim.re_l, sim.lap_coef, sim.lap_model, nf, lap)
        if sim.wall.name == "one-layer":
            wt = sim.wall_terms
            wall_density(p.x, p.kind, nf, wt, np.zeros(nf))
            add_wall_gradient(p.x, p.kind, P, pmin, nl.nbr_off, nl.nbr, sim.g, 0, nf, wt, grad)
            wall_predict(p.x, u, p.kind, nf, wt, lap)
        out.append((grad, lap))
    (g0, l0_), (g1, l1) = out
    np.testing.assert_allclose(g1, g0, rtol=0, atol=ROUNDING * 1000 * np.abs(g0).max())
    np.testing.assert_allclose(l1, l0_, rtol=0, atol=ROUNDING * 1000 * np.abs(l0_).max())
    # below the free surface the multi-layer gradient is the exact one (so are both)
    sim = Simulation(_tank_case(dim, **_radii(rn, rg, rl)))
    xf = sim.particles.x[: sim.particles.n_fluid]
    deep = xf[:, -1] < xf[:, -1].max() - sim.re_g
    assert np.abs(g0[deep, -1] + 9800).max() < 1e-9 * 9800 and deep.sum() > 20


@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_points_by_their_definition(dim):
    """The removed layers' pressure term equals its definition, a direct sum over the pressure
    points v within re_grad of (P_i + P_v) x_iv w / r^2, P_v = max(0, P~_i + rho g . x_iv), P~_i the
    kernel average of the first-layer wall pressures carried to x_i: in the bulk (closed form with
    the tabulated moments) and near the free surface beside a wall (explicit sum, clipped)."""
    sim = Simulation(_tank_case(dim, **{"wall.model": "one-layer"}))
    p, nl, nf, l0 = sim.particles, sim.neighbours, sim.particles.n_fluid, sim.l0
    sim.neighbours.build(p.x, p.kind)
    z_top = p.x[:nf, -1].max()
    P = np.maximum(0.0, 1000 * 9.8 * (z_top - 1.5 * l0 - p.x[:, -1]))  # the top rows at 0
    from emps.physics.operators import wall_pressure

    wall_pressure(p.x, p.kind, P, nl.nbr_off, nl.nbr, sim.re_g, 1000.0, sim.g, 0.5 * l0, nf, p.n_list)
    wt = sim.wall_terms
    wall_density(p.x, p.kind, nf, wt, np.zeros(nf))
    grad = np.zeros((nf, dim))
    add_wall_gradient(p.x, p.kind, P, np.zeros(p.n_total), nl.nbr_off, nl.nbr, sim.g, 0, nf, wt, grad)
    vp = sim.wall.geometry.virtual_points(density_only=False)
    walls = np.nonzero(p.kind == 1)[0]
    ref = np.zeros((nf, dim))
    clipped = 0
    for i in np.nonzero(wt.near[:nf])[0]:
        xi = p.x[i]
        dw = p.x[walls] - xi
        rw = np.sqrt((dw**2).sum(1))
        k = rw < sim.re_g
        w = sim.re_g / np.maximum(rw[k], 0.5 * l0) - 1
        p_wall = (w * (P[walls][k] - 1000 * dw[k] @ sim.g)).sum() / w.sum() if k.any() else P[i]
        rel = vp - xi
        r = np.sqrt((rel**2).sum(1))
        k = r < sim.re_g
        pv_lin = p_wall + 1000 * rel[k] @ sim.g
        clipped += bool((pv_lin < 0).any())
        f = (P[i] + np.maximum(pv_lin, 0)) * (sim.re_g / r[k] - 1) / r[k] ** 2
        ref[i] = sim.grad_coef * (f[:, None] * rel[k]).sum(0)
    assert clipped >= 4  # particles on both paths
    assert np.abs(grad - ref).max() <= 1e-10 * np.abs(ref).max()  # lattice positions: table nodes


@pytest.mark.parametrize("dim", [2, 3])
def test_exact_sums_off_lattice(dim):
    """At random points near walls and corners the tabulated Z matches the direct sum over the
    removed layers within the interpolation error bound, point by point. Multilinear interpolation
    on cells of side h errs by at most (h^2/8) sum_k max|d2f/dx_k^2| for a smooth f; each removed
    point v adds |d2w/dx_k^2| <= 2 re/r_v^3, and a point whose cut-off sphere crosses the cell adds
    a kink of slope jump |w'(re)| = 1/re, worth at most h sqrt(d)/4 / re (all in l0 units; h = 1/32
    in 2D, 1/8 in 3D). The other components (G, M) are checked against the largest bound."""
    sim = Simulation(_tank_case(dim, **{"wall.model": "one-layer"}))
    w, l0 = sim.wall, sim.l0
    rng = np.random.default_rng(7)
    size = np.array(w.geometry_size)
    x = rng.uniform(0, 1, (1500, dim)) * np.r_[size[:-1], size[-1] - 4 * l0]
    x = np.minimum(np.clip(x, 0.25 * l0, None), size - 0.25 * l0)  # d_min from the walls
    kind = np.full(len(x), FLUID, np.int8)
    wt = sim.wall.stepper_terms(sim)._replace(vals=np.zeros((len(x), sim.wall_terms.vals.shape[1])),
                                              near=np.zeros(len(x), np.int8))
    wall_density(np.ascontiguousarray(x), kind, len(x), wt, np.zeros(len(x)))
    vp = w.geometry.virtual_points()
    ref = direct_sums(vp, x, sim.re_n, sim.re_l, sim.re_g, 0)
    h, re = 1.0 / w.nodes_per_l0, sim.re_n / l0
    bound = np.zeros(len(x))
    for a, xi in enumerate(x):
        r = np.sqrt(((vp - xi) ** 2).sum(axis=1)) / l0
        cell = h * np.sqrt(dim)
        bound[a] = (h * h / 8 * dim * (2 * re / r[r < re + cell] ** 3).sum()
                    + cell / 4 / re * np.count_nonzero(np.abs(r - re) < cell))
    err = np.abs(wt.vals - ref)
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
        from emps.walls.one_layer.model import OneLayerWall

        model = OneLayerWall(case)
        model.geometry = g
        model.geometry_size = tank
        ax = [(np.arange(round(t / l0)) + 0.5) * l0 for t in tank]
        grid = np.stack([a.ravel() for a in np.meshgrid(*ax, indexing="ij")], axis=1)
        inside = np.all((grid > np.array(lo)) & (grid < np.array(hi)), axis=1)
        pts = grid[~inside][::3]
        z = exact_density(model, pts)
        ref = direct_sums(g.virtual_points(), pts, 3.5 * l0, 3.5 * l0, 3.5 * l0, 0)[:, 0]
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
    """The compiled element_distance against brute force (closest point of a dense sampling of the
    element) on a tilted segment (2D), a tilted rectangle and a tilted convex pentagon (3D): signed
    plane distance, facing flag, and the distance to the element, exact for segments and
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
            s, out2 = element_distance(xi[None, :], 0, planes, edges, counts, 0)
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
    sim = Simulation(load_case("hydrostatic", {"wall.model": "one-layer", "wall.density_function": "polynomial", **QUIET}))
    poly = sim.wall.polynomial
    n0 = sim.c_n.n0
    fresh = samples_from_exact(sim.wall, seed=11)
    for k in (1, 2):
        s, z = fresh[k]
        sel = z >= 0.01 * n0
        rel = np.max(np.abs(poly.evaluate(s, k)[sel] - z[sel]) / z[sel])
        assert rel <= 1.25 * poly.max_rel_error[k], (k, rel, poly.max_rel_error[k])
        assert np.max(np.abs(poly.evaluate(s, k) - z)) / n0 < 0.005  # and small in density terms
    assert poly.max_rel_error[1] < 0.06
    # the compiled polynomial (what the run adds) equals the numpy one at the particles
    nf = sim.particles.n_fluid
    n_star = np.zeros(nf)
    wall_density(sim.particles.x, sim.particles.kind, nf, sim.wall_terms, n_star)
    from emps.walls.one_layer.wallfit import classify

    k, s = classify(sim.wall.geometry, sim.particles.x[:nf], 2.0, 2)
    ref = np.zeros(nf)
    for kk in (1, 2):
        ref[k == kk] = poly.evaluate(s[k == kk], kk)
    np.testing.assert_allclose(n_star, ref, atol=1e-12)
    assert (ref > 0).sum() > 100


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
    sim = Simulation(load_case("hydrostatic", {"resolution.l0": 0.024, "wall.model": "one-layer", **QUIET}))
    p = sim.particles
    sim.neighbours.build(p.x, p.kind)
    t, pa, peak = [], [], 0.0
    while sim.t < 1.5:
        sim.step(sim.timestep(sim.umax))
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
    sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024, "time.end": 0.6, "wall.model": "one-layer", **QUIET}))
    res = sim.run(tmp_path, progress=False)
    assert res.status == "completed" and res.summary["n_out"] == 0
    p = sim.particles
    xf = p.x[: p.n_fluid]
    dmin = res.summary["derived"]["wall"]["min_distance_m"]
    assert xf[:, 0].min() >= dmin - 1e-12 and xf[:, 0].max() <= 0.864 - dmin + 1e-12 and xf[:, 1].min() >= dmin - 1e-12
    assert res.probes["front"][-1] > 0.8  # the surge reached the far wall


def _one_layer_run(threads, engine):
    numba.set_num_threads(threads)
    try:
        sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024, "wall.model": "one-layer"}), engine=engine)
        if engine:  # through the impact: the impermeability acts
            sim.advance_engine(np.inf, max_steps=2500)
        else:
            sim.neighbours.build(sim.particles.x, sim.particles.kind)
            for _ in range(200):
                sim.step(sim.timestep(sim.umax))
        return sim
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


@pytest.mark.parametrize("engine", [True, False])
def test_one_layer_bit_identical_on_one_and_two_threads(engine):
    """The engine (2500 steps, with impermeability activations) and the reference step (200)."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    sa, sb = _one_layer_run(1, engine), _one_layer_run(2, engine)
    a, b = sa.particles, sb.particles
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and np.array_equal(a.pressure, b.pressure)
    assert np.array_equal(sa.wall_terms.wall_min, sb.wall_terms.wall_min)
    assert np.array_equal(sa.wall_terms.contacts, sb.wall_terms.contacts)
    if engine:
        assert sa.wall_terms.contacts.sum() > 0


@pytest.mark.parametrize("case", ["dambreak", "hydrostatic"])
def test_builtin_cases_run_with_one_layer(case, tmp_path):
    assert main(["run", case, "--quiet", "--out", str(tmp_path), "--set", "time.end=0.01",
                 "--set", "wall.model=one-layer", "--set", "output.vtu=false", "--set", "output.snapshots=false"]) == 0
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
                 "--set", f"wall.polynomial_file={out}", "--set", "output.vtu=false", "--set", "output.snapshots=false"]) == 0
    s = json.loads((run / "summary.json").read_text())
    assert s["derived"]["wall"]["polynomial"]["source"].startswith("emps wallfit")
    assert main(["run", "dambreak", "--quiet", "--out", str(run), "--set", "kernel.radius_density=2.1",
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
