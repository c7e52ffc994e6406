"""Box obstacles (``geometry.obstacles``, walls/obstacles.py) with both wall models: no fluid
inside a box, wall particles filling it to the wall's depth, the one-layer wall's planar faces
(distances against brute force) and its removed layers (number density equal to the multi-layer
wall's around the box, also for a box off the tank's lattice, and the direct sum over the removed
points), and a 3D dam break onto a box in the engine (no fluid enters it; the number density of
the flow is the direct sum over the particles and the removed layers)."""

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from emps import Simulation, load_case
from emps.case.schema import CaseError
from emps.particles import OUT
from emps.walls.one_layer import terms as T
from wall_elements import element_distances, engine_density, input_order, removed_density
from emps.geometry.obstacles import obstacle_boxes

ROUNDING = 1e-12  # relative; sums of ~100 terms of size <= re/r in double precision
L0 = 0.02


def _case(dim, box_lo, box_hi, fluid_top=None, l0=L0, **over):
    """A small tank full of water (to ``fluid_top``) around one box obstacle."""
    tank = [0.3, 0.2] if dim == 2 else [0.26, 0.2, 0.2]
    top = fluid_top if fluid_top is not None else 0.16
    data = {"case": {"name": f"ob{dim}d", "dim": dim},
            "fluid": {"gravity": [0.0] * (dim - 1) + [-9.8]},
            "resolution": {"l0": l0},
            "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
            "geometry": {"tank": tank, "fluid": [{"min": [0.0] * dim, "max": tank[:-1] + [top]}],
                         "obstacles": [{"min": box_lo, "max": box_hi}]},
            "output": {"vtu": False, "snapshots": False}}
    return load_case(data, over)


BOXES = {  # (dim, lo, hi): free and grounded, on and off (by l0/2) the tank's lattice
    "2d-grounded": (2, [0.10, 0.0], [0.18, 0.08]),
    "2d-free-off": (2, [0.09, 0.05], [0.17, 0.11]),
    "3d-grounded-off": (3, [0.07, 0.05, 0.0], [0.15, 0.13, 0.08]),
    "3d-free": (3, [0.08, 0.06, 0.04], [0.16, 0.14, 0.10]),
}


def _brute_depth(x, lo, hi, exposed, l0):
    """Depth (in lattice layers, 1 next to the fluid) of points inside a box, from their Euclidean
    distances to its exposed face planes: ceil(distance / l0)."""
    dist = np.full(len(x), np.inf)
    for k, (low, high) in enumerate(exposed):
        if low:
            dist = np.minimum(dist, x[:, k] - lo[k])
        if high:
            dist = np.minimum(dist, hi[k] - x[:, k])
    return np.ceil(dist / l0 - 1e-9).astype(int)


@pytest.mark.parametrize("which", list(BOXES))
def test_no_fluid_inside_and_walls_fill_the_box(which):
    dim, lo, hi = BOXES[which]
    case = _case(dim, lo, hi)
    sim = Simulation(case)  # (not stepped: particles in their original order)
    p = sim.particles
    xf = p.x[: p.n_fluid]
    lo_a, hi_a = np.array(lo), np.array(hi)
    # every fluid particle at least l0/2 from the box (the first fluid layer of a wall)
    gap = np.sqrt((np.maximum(0, np.maximum(lo_a - xf, xf - hi_a)) ** 2).sum(axis=1))
    assert gap.min() >= 0.5 * L0 * (1 - 1e-9)
    # and only the particles the box displaces are missing: the block's lattice points outside the box
    n_in = [round(t / L0) for t in case.geometry.tank[:-1]] + [round(0.16 / L0)]
    grid = np.stack([g.ravel() for g in np.meshgrid(*[(np.arange(n) + 0.5) * L0 for n in n_in], indexing="ij")], 1)
    outside = ~np.all((grid > lo_a - 0.5 * L0 + 1e-12) & (grid < hi_a + 0.5 * L0 - 1e-12), axis=1)
    assert p.n_fluid == outside.sum() < len(grid)
    # multi-layer wall: the box's cells, WALL up to wall_layers deep, DUMMY to total_layers
    w = sim.wall
    box = obstacle_boxes(case)[0]
    kind_of = {}
    n_cells = [round((b - a) / L0) for a, b in zip(lo, hi)]
    cells = np.stack([g.ravel() for g in np.meshgrid(*[a + (np.arange(n) + 0.5) * L0 for a, n in zip(lo, n_cells)],
                                                     indexing="ij")], 1)
    depth = _brute_depth(cells, lo_a, hi_a, box.exposed, L0)
    key = lambda a: set(map(tuple, np.round(a / L0 * 4).astype(int)))  # noqa: E731
    walls = p.x[p.n_fluid: p.n_fluid + p.n_wall]
    dummies = p.x[p.n_fluid + p.n_wall: p.n_total]
    in_box = lambda a: a[np.all((a > lo_a) & (a < hi_a), axis=1)]  # noqa: E731
    kind_of["wall"] = key(in_box(walls))
    kind_of["dummy"] = key(in_box(dummies))
    assert kind_of["wall"] == key(cells[depth <= w.wall_layers])
    assert kind_of["dummy"] == key(cells[(depth > w.wall_layers) & (depth <= w.total_layers)])
    grounded = lo[-1] == 0.0
    assert box.exposed[-1][0] == (not grounded)


@pytest.mark.parametrize("which", list(BOXES))
def test_one_layer_box_faces_distance_brute_force(which):
    """The one-layer wall's box faces: for random points around the box, the signed plane distance
    and the distance to each face (sqrt(s^2 + out^2), exact for rectangles and segments) equal a
    brute-force distance to a dense sampling of the face (within the sampling's half spacing)."""
    dim, lo, hi = BOXES[which]
    case = _case(dim, lo, hi, **{"wall.model": "one-layer"})
    g = Simulation(case).wall.geometry
    faces = g.elements[-(2 * dim - (lo[-1] == 0.0)):]  # the box's faces come after the tank's
    assert len(faces) == 2 * dim - (lo[-1] == 0.0)
    planes, edges, counts = g.element_arrays()
    first = len(g.elements) - len(faces)
    rng = np.random.default_rng(7)
    lo_a, hi_a = np.array(lo), np.array(hi)
    x = lo_a - 0.05 + rng.uniform(0, 1, (250, dim)) * (hi_a - lo_a + 0.1)
    x = x[~np.all((x > lo_a) & (x < hi_a), axis=1)]  # outside the box (the fluid side)
    got = element_distances(x, planes, edges, counts)[:, first:]
    m = 100 if dim == 3 else 2000
    for a, el in enumerate(faces):
        k = int(np.argmax(np.abs(el.normal)))
        axes = [q for q in range(dim) if q != k]
        val = lo_a[k] if el.normal[k] < 0 else hi_a[k]
        assert abs(el.offset - el.normal[k] * val) < 1e-12  # the face's plane, normal outward (to the fluid)
        grids = np.meshgrid(*[np.linspace(lo_a[q], hi_a[q], m) for q in axes], indexing="ij")
        pts = np.empty((grids[0].size, dim))
        pts[:, k] = val
        for q, gq in zip(axes, grids):
            pts[:, q] = gq.ravel()
        brute = np.sqrt(((x[:, None, :] - pts[None]) ** 2).sum(-1)).min(axis=1)
        s = got[:, a, 0]
        assert np.allclose(s, (x[:, k] - val) * el.normal[k], atol=1e-12)
        h = max(hi_a[q] - lo_a[q] for q in axes) / (m - 1)
        d = np.sqrt(s**2 + got[:, a, 1])
        assert np.all(d <= brute + 1e-12) and np.all(brute - d <= 0.5 * h * np.sqrt(dim - 1) + 1e-12)
        facing = got[:, a, 1] == 0.0
        inside_proj = np.all([(x[:, q] >= lo_a[q]) & (x[:, q] <= hi_a[q]) for q in axes], axis=0)
        assert np.array_equal(facing, inside_proj)


@numba.njit
def _wall_density(X, wf, wi, wp, out):
    """The engine's one-layer density term (near-wall mask included) at the columns of X."""
    for i in range(X.shape[1]):
        out[i] = T.density(2, i, X, wf, wi, wp) if X.shape[0] == 2 else T.density(3, i, X, wf, wi, wp)


def _direct_density(points, x, re):
    """Numpy: sum of w(r; re) over ``points`` [m, d] at each of ``x`` [k, d] (pairs at r = 0 left out)."""
    tree = cKDTree(points)
    out = np.zeros(len(x))
    for a, xi in enumerate(x):
        r = np.sqrt(((points[tree.query_ball_point(xi, re)] - xi) ** 2).sum(1))
        out[a] = (re / r[(r > 0) & (r < re)] - 1).sum()
    return out


@pytest.mark.parametrize("which", ["3d-grounded-off", "3d-free", "2d-free-off"])
def test_one_layer_density_equals_multilayer_around_box(which):
    """With a box in the water, the engine's number density with the one-layer wall's exact removed
    layers (tank and box) gives every fluid particle the multi-layer wall's, to rounding: also
    around a box off the tank's lattice, whose layers sit half a spacing from the fluid's (table
    nodes every l0/8); and the removed layers' share is the direct sum over their points."""
    dim, lo, hi = BOXES[which]
    radii = {f"kernel.radius_{k}": 3.5 for k in ("density", "gradient", "laplacian")}  # 3 layers, 2 removed
    multi, one = [Simulation(_case(dim, lo, hi, **{"wall.model": model, **radii})) for model in ("particles", "one-layer")]
    nf = one.particles.n_fluid
    assert np.array_equal(multi.particles.x[: multi.particles.n_fluid], one.particles.x[:nf])
    xf = one.particles.x[:nf].copy()
    n_multi, n_one = engine_density(multi), engine_density(one)
    assert np.abs(n_one - n_multi).max() <= ROUNDING * n_multi.max()
    z = np.zeros(nf)
    _wall_density(np.ascontiguousarray(xf.T), *one.engine.term_data, z)
    z_ref = _direct_density(one.wall.geometry.virtual_points(), xf, one.params.re_density)
    assert np.abs(z - z_ref).max() <= ROUNDING * n_multi.max()
    # the box's removed layers matter: particles next to the box get part of their density from them
    lo_a, hi_a = np.array(lo), np.array(hi)
    near = np.sqrt((np.maximum(0, np.maximum(lo_a - xf, xf - hi_a)) ** 2).sum(axis=1)) <= L0 * (1 + 1e-9)
    assert near.sum() > 10
    # (off the lattice the first fluid layer is l0 from the face, the removed layers 2-3 l0: ~1 % of n0)
    assert z[near].max() > 0.005 * one.params.n0


def test_obstacle_keys_are_checked():
    for bad, msg in (({"min": [0.1, 0.0], "max": [0.2, 0.1]}, "need 3 components"),
                     ({"min": [0.1, 0.0, 0.0], "max": [0.05, 0.1, 0.1]}, "below max"),
                     ({"min": [0.1, 0.0, 0.0], "max": [0.4, 0.1, 0.1]}, "outside the tank"),
                     ({"min": [0.1, 0.0, 0.0], "max": [0.12, 0.1, 0.1]}, "thinner")):
        with pytest.raises(CaseError, match=rf"key 'geometry.obstacles.0': .*{msg}"):
            load_case({"case": {"dim": 3}, "fluid": {"gravity": [0, 0, -9.8]}, "resolution": {"l0": 0.02},
                       "geometry": {"tank": [0.3, 0.2, 0.2], "fluid": [{"min": [0, 0, 0], "max": [0.3, 0.2, 0.1]}],
                                    "obstacles": [bad]}})


@pytest.mark.parametrize("overrides", [
    {},
    {"gradient.model": "cmps", "pressure.model": "linear"},
    {"wall.model": "one-layer"},  # the one-layer wall's engine terms with a box (faces, edges, corners)
])
def test_3d_dam_break_onto_a_box(overrides):
    """A small 3D dam break onto a grounded box off the tank's lattice, 400 steps in the engine:
    the water reaches the box (and goes round it) and no fluid particle is ever inside it; at the
    end the engine's number density is the direct sum over the particles (and, for the one-layer
    wall, its removed layers, within the tables' interpolation bound: 0.1 in 3D, test_one_layer.py)
    and every particle is at least d_min outside every one-layer wall element it faces."""
    case = load_case({"case": {"name": "db3box", "dim": 3},
                      "fluid": {"gravity": [0.0, 0.0, -9.8], "viscosity": 1e-3},
                      "resolution": {"l0": 0.03},
                      "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
                      "geometry": {"tank": [0.6, 0.24, 0.45], "fluid": [{"min": [0, 0, 0], "max": [0.15, 0.24, 0.3]}],
                                   "obstacles": [{"min": [0.195, 0.045, 0.0], "max": [0.285, 0.195, 0.09]}]},
                      "output": {"vtu": False, "snapshots": False}}, overrides)
    sim = Simulation(case)
    lo, hi = np.array([0.195, 0.045, 0.0]), np.array([0.285, 0.195, 0.09])
    for _ in range(4):
        sim.advance_engine(np.inf, max_steps=100)
        sim.check()
        xf = sim.particles.x[: sim.particles.n_fluid][sim.particles.kind[: sim.particles.n_fluid] != OUT]
        assert not np.any(np.all((xf > lo) & (xf < hi), axis=1))
    assert sim.steps == 400 and sim.umax > 0.5  # the column is collapsing
    assert xf[:, 0].max() > lo[0]  # the water has reached the box (and goes round it)
    x, kind = input_order(sim)
    nf = sim.particles.n_fluid
    live = kind[:nf] != OUT
    re = sim.params.re_density
    pairs = _direct_density(x[kind != OUT], x[:nf], re)
    n_eng = engine_density(sim)
    z = np.zeros(nf)
    tol = np.full(nf, ROUNDING * sim.params.n0)
    if sim.wall.name == "one-layer":
        z, bound = removed_density(sim, x[:nf])
        tol += bound
        s, facing = sim.wall.geometry.distances(x[:nf][live])
        # (a face also "faces" the particles beyond the box, at s < -(box width): f_imp looks
        # within l0 of the plane only, and no particle is inside the box)
        near = facing & (s > -sim.l0)
        assert np.all(s[near] >= sim.wall.min_distance - 1e-12 * sim.l0), s[near].min()
        assert (z[live] > 0.01 * sim.params.n0).sum() > 20  # the removed layers are exercised (36 measured)
    err = np.abs(n_eng - pairs - z)
    assert np.all(err[live] <= tol[live]), (err - tol)[live].max()


def test_fluid_entirely_inside_an_obstacle_is_bad_input(tmp_path):
    from emps.cli import main

    code = main(["run", "dambreak3d", "--out", str(tmp_path), "--set", "geometry.fluid.0.min=[0.7,0.4,0.0]",
                 "--set", "geometry.fluid.0.max=[0.8,0.6,0.1]"])
    assert code == 2
