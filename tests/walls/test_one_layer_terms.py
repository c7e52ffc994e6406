"""The engine's one-layer wall (``walls/one_layer/terms.py``, code 1) in runs.

The terms are evaluated per particle inside the engine's passes (removed layers' density at x**,
Laplacian weight at x^k, pressure points at x**, ``f_imp`` after both position updates); the
fluid is re-sorted by cell at list builds. These tests check what the engine computes against
independent computations: the number density of a moving flow against numpy sums over the
particles plus the removed layers' explicit lattice points (``wall.geometry.virtual_points()``)
or the numpy polynomial; ``f_imp`` against its definition on hand-placed particles; and, through
impacts, physical bounds (no particle past a wall it faces, no particle lost) and the consistency
of the impermeability's diagnostics, kept by original particle index.
"""

import numpy as np
import pytest
from numba import njit
from scipy.spatial import cKDTree

from emps import Simulation, load_case
from emps.particles import OUT
from emps.walls.one_layer import terms as T
from emps.walls.one_layer.wallfit import classify
from wall_elements import engine_density, input_order, removed_density

ROUNDING = 1e-12  # relative; sums of ~100 terms of size <= re/r in double precision
QUIET = {"output.vtu": False, "output.snapshots": False}
COARSE = {"resolution.l0": 0.024, "wall.model": "one-layer", **QUIET}


def _column_3d(**over):
    """A 3D water column in a corner of a small tank: it collapses onto the floor, two side walls
    and their edges and corners, and hits the far wall."""
    data = {"case": {"name": "column3d", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8]},
            "resolution": {"l0": 0.012},
            "geometry": {"tank": [0.144, 0.072, 0.096],
                         "fluid": [{"min": [0.0, 0.0, 0.0], "max": [0.048, 0.072, 0.072]}]},
            "output": {"vtu": False, "snapshots": False}, "wall": {"model": "one-layer"}}
    return load_case(data, over)


def _pair_density(sim):
    """Numpy: sum of w(r; re_n) at each fluid particle over every other particle in the run
    (fluid and first-layer wall, none taken out), original order; 0 for a particle taken out."""
    x, kind = input_order(sim)
    nf, re = sim.particles.n_fluid, sim.params.re_density
    live = np.nonzero(kind != OUT)[0]
    tree = cKDTree(x[live])
    out = np.zeros(nf)
    for i in range(nf):
        if kind[i] == OUT:
            continue
        j = live[tree.query_ball_point(x[i], re)]
        r = np.sqrt(((x[j] - x[i]) ** 2).sum(1))
        r = r[(r > 0) & (r < re)]
        out[i] = (re / r - 1).sum()
    return out


def _polynomial_density(sim, x):
    """Numpy: the fitted polynomial (eq 19, 21, three walls in 3D) at points x [m, d]."""
    poly, d = sim.wall.polynomial, sim.params.dim
    k, s = classify(sim.wall.geometry, x, sim.case.kernel.radius_density - 1.5, d)
    z = np.zeros(len(x))
    for kk in range(1, d + 1):
        if (k == kk).any():
            z[k == kk] = poly.evaluate(s[k == kk], kk)
    return z


def _check_density_against_direct_sums(sim):
    """The engine's number density at the run's current positions = numpy pair sums over the
    particles + the removed layers' Z (direct sum, within the table's interpolation bound; or the
    numpy polynomial, to rounding). Returns how many fluid particles had a removed-layer share."""
    x, kind = input_order(sim)
    nf, n0 = sim.particles.n_fluid, sim.params.n0
    n_eng, pairs = engine_density(sim), _pair_density(sim)
    live = kind[:nf] != OUT
    if sim.wall.density_function == "polynomial":
        z = _polynomial_density(sim, x[:nf])
        err = np.abs(n_eng - pairs - z)[live]
        assert err.max() <= ROUNDING * n0, err.max()
    else:
        z, bound = removed_density(sim, x[:nf])
        err = np.abs(n_eng - pairs - z)[live]
        assert np.all(err <= bound[live] + ROUNDING * n0), (err - bound[live]).max()
    assert (z[live] > 0.01 * n0).sum() > 20  # many particles near walls: the term is exercised
    return int((z[live] > 0).sum())


def _check_inside_walls(sim):
    """Every fluid particle is at least d_min (less rounding) on the fluid side of every wall
    element it faces: the constraint is the last thing of each step."""
    x, kind = input_order(sim)
    nf = sim.particles.n_fluid
    xf = x[:nf][kind[:nf] != OUT]
    s, facing = sim.wall.geometry.distances(xf)
    dmin = sim.wall.min_distance
    assert np.all(s[facing] >= dmin - 1e-12 * sim.l0), s[facing].min()


def _check_diagnostics(sim):
    """The impermeability's diagnostics by original index: a particle was stopped (contacts > 0)
    exactly when its closest recorded approach is below d_min (both are recorded at the same
    moment, after the corrector); the summary's numbers are those arrays'."""
    w = sim.wall
    dmin = w.min_distance
    assert len(w.wall_min) == len(w.contacts) == sim.particles.n_fluid
    assert np.array_equal(w.contacts > 0, w.wall_min < dmin)
    d = w.describe()
    assert d["impermeability_activations"] == int(w.contacts.sum())
    assert d["particles_stopped_by_impermeability"] == int(np.count_nonzero(w.contacts))
    assert d["closest_wall_approach_m"] == pytest.approx(float(w.wall_min.min()))
    assert d["closest_wall_approach_m"] > 0  # no particle was ever found past a wall
    return d


@pytest.mark.parametrize("overrides", [
    {},
    {"wall.density_function": "polynomial"},
    {"gradient.model": "min", "laplacian.model": "higher-order", "pressure.model": "linear"},
    # re_grad < re_n: a pressure-carrying removed layer plus density-only ("dummy") layers
    {"gradient.model": "cmps", "kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1,
     "kernel.radius_laplacian": 2.1},
])
def test_engine_one_layer_flow_density_is_the_direct_sum(overrides):
    """400 steps of the coarse dam break (the column's collapse along the floor and the left wall,
    its free surface beside the wall: the clipped pressure-point sum; list rebuilds and fluid
    re-sorting): the flow is moving and off the lattice, every particle is still inside the walls,
    and the engine's number density there is the direct sum over the particles and the removed
    layers (within the table's interpolation bound; the polynomial to rounding)."""
    sim = Simulation(load_case("dambreak", {**COARSE, **overrides}))
    sim.advance_engine(np.inf, max_steps=400)
    sim.check()
    assert sim.steps == 400 and sim.umax > 0.5 and sim.particles.n_out == 0
    assert sim.list_builds[0] > 1  # re-sorted at least once after the first build
    _check_inside_walls(sim)
    _check_density_against_direct_sums(sim)


def test_engine_one_layer_impact_and_diagnostics():
    """2500 steps of the coarse dam break, through the impact on the far wall, where the
    impermeability acts (36 times, measured; here > 10): no particle lost or past a wall, the
    diagnostics consistent. And they are kept by original particle index: after one step (the
    fluid already re-sorted by cell) exactly the particles that started within l0 of a wall they
    face have a recorded approach, their starting distance to within 1e-3 l0 (a first step's
    motion: measured 3e-5 l0, the fall g dt^2 is 2.4e-5 l0; rows are l0 apart)."""
    sim = Simulation(load_case("dambreak", COARSE))
    x0 = sim.particles.x[: sim.particles.n_fluid].copy()  # original order: no step taken yet
    s0, facing = sim.wall.geometry.distances(x0)
    s0 = np.where(facing & (np.abs(s0) < sim.l0), s0, np.inf).min(axis=1)
    sim.advance_engine(np.inf, max_steps=1)
    nf = sim.particles.n_fluid
    assert not np.array_equal(sim.particles.ids[:nf], np.arange(nf))  # slots are not original indices
    assert np.isfinite(s0).sum() > 20
    assert np.array_equal(np.isfinite(sim.wall.wall_min), np.isfinite(s0))
    fin = np.isfinite(s0)
    np.testing.assert_allclose(sim.wall.wall_min[fin], s0[fin], rtol=0, atol=1e-3 * sim.l0)
    sim.advance_engine(np.inf, max_steps=2499)
    sim.check()
    assert sim.particles.n_out == 0
    _check_inside_walls(sim)
    d = _check_diagnostics(sim)
    assert d["impermeability_activations"] > 10


@njit
def _constrain_all(X, U, slots, record, wf, wi, wp):
    for i in range(X.shape[1]):
        T.constrain(2, i, X, U, slots[i], record, wf, wi, wp)


def test_impermeability_by_its_definition():
    """``f_imp`` on hand-placed particles in the 2D dam-break tank (floor y = 0, walls x = 0 and
    x = L): a particle facing an element closer than d_min goes to d_min along the element's
    normal and loses (1 + e) of its velocity towards it (a particle moving away keeps its
    velocity); one in a corner is put back from both walls; one within l0 but beyond d_min, or
    farther, is left alone. With ``record``, the activations and the closest approach before the
    correction go to the particle's slot (its original index), not its column."""
    sim = Simulation(load_case("dambreak", COARSE))
    l0, e = sim.l0, sim.params.collision.cfg.restitution
    L = sim.wall.geometry_size[0]
    dmin = sim.wall.min_distance
    assert 0 < dmin < 0.5 * l0 and 0 < e < 1
    #            x,             y,          u,    v     expected x, y,          u,           v        hits closest
    cases = [(0.3, 0.1 * l0, 0.0, -2.0, 0.3, dmin, 0.0, 2.0 * e, 1, 0.1 * l0),   # onto the floor
             (0.4, 0.2 * l0, 0.5, 1.0, 0.4, dmin, 0.5, 1.0, 1, 0.2 * l0),      # moving away: kept
             (L - 0.05 * l0, 0.3, 3.0, 0.1, L - dmin, 0.3, -3.0 * e, 0.1, 1, 0.05 * l0),  # right wall
             (0.1 * l0, 0.15 * l0, -1.0, -1.0, dmin, dmin, e, e, 2, 0.1 * l0),  # corner: both walls
             (0.5, 0.8 * l0, 0.0, -1.0, 0.5, 0.8 * l0, 0.0, -1.0, 0, 0.8 * l0),  # within l0, > d_min
             (0.5, 3.0 * l0, 0.0, -1.0, 0.5, 3.0 * l0, 0.0, -1.0, 0, np.inf)]  # out of reach
    c = np.array(cases)
    slots = np.array([4, 0, 5, 2, 1, 3], np.int64)  # columns are not slots
    for record in (False, True):
        wf, wi, wp, wall_min, contacts = sim.wall.pack(sim.wall.wall_data(sim.params), len(c))
        X = np.ascontiguousarray(c[:, :2].T)
        U = np.ascontiguousarray(c[:, 2:4].T)
        _constrain_all(X, U, slots, record, wf, wi, wp)
        np.testing.assert_allclose(X.T, c[:, 4:6], rtol=0, atol=1e-15)
        np.testing.assert_allclose(U.T, c[:, 6:8], rtol=0, atol=1e-14)
        if record:
            assert np.array_equal(contacts[slots], c[:, 8].astype(int))
            np.testing.assert_allclose(wall_min[slots], c[:, 9], rtol=1e-12)
        else:
            assert not contacts.any() and np.all(np.isinf(wall_min))


@pytest.mark.parametrize("steps,overrides", [(1500, {}), (300, {"wall.density_function": "polynomial"})])
def test_engine_one_layer_3d(steps, overrides):
    """3D (floor, side walls, their edges and corners; the three-wall polynomial): a collapsing
    column (1500 steps: through its impact on the far wall, where the impermeability acts, 170
    times measured; here > 10) loses no particle, none is past a wall, the diagnostics are
    consistent, and the engine's number density is the direct sum over the particles and the
    removed layers (or the numpy polynomial) at the final positions."""
    sim = Simulation(_column_3d(**overrides))
    sim.advance_engine(np.inf, max_steps=steps)
    sim.check()
    assert sim.steps == steps and sim.particles.n_out == 0 and sim.umax > 0.3
    _check_inside_walls(sim)
    d = _check_diagnostics(sim)
    if not overrides:
        assert d["impermeability_activations"] > 10
    _check_density_against_direct_sums(sim)


def test_engine_initial_density_includes_the_removed_layers():
    """The engine's number density at the initial lattice (the first output) is the numpy sum
    over the particles plus the removed layers' explicit points, to rounding (lattice positions
    are table nodes); the removed layers give the particles next to a wall ~10 % of n0."""
    sim = Simulation(load_case("dambreak", COARSE))
    x, _ = input_order(sim)
    nf = sim.particles.n_fluid
    n_eng, pairs = engine_density(sim), _pair_density(sim)
    z, _ = removed_density(sim, x[:nf])
    np.testing.assert_allclose(n_eng, pairs + z, rtol=1e-13, atol=0)
    assert n_eng.min() < 0.9 * n_eng.max()  # free-surface particles; and the wall rows are covered:
    wall_rows = x[:nf, 0] < 0.02
    # (measured: Z >= 10.6 % of n0 in the first row, l0/2 from the wall)
    assert n_eng[wall_rows].min() > 0.5 * n_eng.max() and z[wall_rows].min() > 0.08 * sim.params.n0


@pytest.mark.parametrize("dim", [2, 3])
def test_near_wall_mask_is_conservative(dim):
    """The engine skips a particle's wall terms when its near-wall mask cell says no term can act
    there: at random points over the whole tank and around it, wherever the exact reach tests
    (virtual box within the table reach, any or pressure-carrying; wall element within l0 while
    facing it) pass, the mask has the bit; and (2D) it does skip the tank's interior."""

    @njit
    def tests(X, wf, wi, wp, out):
        D = X.shape[0]
        for i in range(X.shape[1]):
            m = T._mask(D, i, X, wf, wi, wp) if D == 3 else T._mask(2, i, X, wf, wi, wp)
            a = T._near_any_box(D, i, X, wf, wi, wp, True)
            b = T._near_any_box(D, i, X, wf, wi, wp, False)
            c = False  # the exact test of f_imp: within l0 of an element's plane while facing it
            for e in range(wi[0, T.H_NE]):
                pd, out2 = T._element_distance(D, wf, wi, e, X[0, i], X[1, i], X[2, i] if D == 3 else 0.0)
                c = c | ((abs(pd) < wp.l0) & (out2 == 0.0))
            out[0, i] = m
            out[1, i] = (1 if a else 0) | (2 if b else 0) | (4 if c else 0)

    case = load_case("dambreak", COARSE) if dim == 2 else _column_3d()
    sim = Simulation(case)
    wf, wi, wp = sim.engine.term_data
    tank = np.asarray(case.geometry.tank)
    rng = np.random.default_rng(3)
    X = np.ascontiguousarray((rng.uniform(-0.2, 1.2, (200_000 if dim == 2 else 400_000, dim)) * tank).T)
    out = np.zeros((2, X.shape[1]), np.int64)
    tests(X, wf, wi, wp, out)
    exact, mask = out[1], out[0]
    for bit in (T.MASK_ANY_BOX, T.MASK_PRESSURE_BOX, T.MASK_ELEMENT):
        assert np.all(mask[(exact & bit) != 0] & bit), bit
        assert (exact & bit).sum() > 100
    if dim == 2:  # (the small 3D tank is within reach of a wall everywhere)
        inside = np.all((X.T > 0.3 * tank) & (X.T < 0.7 * tank), axis=1)
        assert inside.sum() > 1000 and not np.any(mask[inside])
