"""The fast engine's one-layer wall (``walls/terms.py``, code 1) against the reference step's.

The reference step (``stepper`` with the hooks of ``walls/one_layer.py``) is the specification.
The engine evaluates the same terms per particle (removed layers' density at x**, Laplacian
weight at x^k, pressure points at x**, ``f_imp`` after both position updates), re-sorts the fluid
and sums the pairs in another order, so the two runs differ by rounding only: after a few
hundred steps of a flow that is not yet chaotic, by far less than 1e-9 m (as the multi-layer
wall in test_engine.py); through an impact, where rounding differences grow, still by orders of
magnitude less than any term of the model (a missing or wrong wall term moves particles by
millimetres within a few steps).
"""

import numpy as np
import pytest

from emps import Simulation, load_case

QUIET = {"output.vtu": False, "output.snapshots": False}
COARSE = {"resolution.l0": 0.024, "wall.model": "one-layer", **QUIET}


def _column_3d(**over):
    """A 3D water column in a corner of a small tank: it collapses onto the floor, two side walls
    and their edges and corners, and hits the far wall."""
    data = {"case": {"name": "column3d", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8]},
            "resolution": {"l0": 0.012},
            "geometry": {"tank": [0.144, 0.072, 0.096], "fluid": [{"min": [0.0, 0.0, 0.0], "max": [0.048, 0.072, 0.072]}]},
            "output": {"vtu": False, "snapshots": False}, "wall": {"model": "one-layer"}}
    return load_case(data, over)


def _reference_and_engine(case, steps):
    ref = Simulation(case, engine=False)
    ref.neighbours.build(ref.particles.x, ref.particles.kind)
    eng = Simulation(case)
    assert eng.engine is not None  # the one-layer wall runs on the engine
    for _ in range(steps):
        ref.step(ref.timestep(ref.umax))
        ref.check()
    eng.advance_engine(np.inf, max_steps=steps)
    # dt follows the largest speed, which differs by rounding: the times by 2e-11 after an impact
    assert eng.steps == steps and eng.t == pytest.approx(ref.t, rel=1e-9)
    return ref, eng


def _difference(ref, eng):
    o = eng.particles.slots_in_input_order()
    p, q = eng.particles, ref.particles
    return (np.abs(p.x[o] - q.x).max(), np.abs(p.u[o] - q.u).max() / np.abs(q.u).max(),
            np.abs(p.pressure[o] - q.pressure).max() / np.abs(q.pressure).max())


@pytest.mark.parametrize("overrides", [
    {},
    {"wall.density_function": "polynomial"},
    {"gradient.model": "min", "laplacian.model": "higher-order", "pressure.model": "linear"},
    # re_grad < re_n: a pressure-carrying removed layer plus density-only ("dummy") layers
    {"gradient.model": "cmps", "kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1,
     "kernel.radius_laplacian": 2.1},
])
def test_engine_one_layer_follows_the_reference(overrides):
    """400 steps of the coarse dam break (the column's collapse along the floor and the left wall,
    its free surface beside the wall: the clipped pressure-point sum; list rebuilds and fluid
    re-sorting): positions agree to 1e-9 m, velocities and pressures to 1e-8 relative (measured
    1e-13 m, 2e-11 and 8e-11: rounding amplified by the steep pressure law over 400 steps)."""
    ref, eng = _reference_and_engine(load_case("dambreak", {**COARSE, **overrides}), 400)
    dx, du, dp = _difference(ref, eng)
    assert dx < 1e-9 and du < 1e-8 and dp < 1e-8, (dx, du, dp)


def test_engine_one_layer_impact_and_diagnostics():
    """2500 steps of the coarse dam break, through the impact on the far wall, where the
    impermeability acts (36 times, measured): the engine's activations and closest approach
    (kept by original particle index, so summaries and checkpoints read them as before) are the
    reference's, and the flows agree to 1e-5 m (measured 2e-7 m: rounding differences grow in the
    splash; a wrong wall term gives millimetres)."""
    ref, eng = _reference_and_engine(load_case("dambreak", COARSE), 2500)
    dx, _, _ = _difference(ref, eng)
    assert dx < 1e-5, dx
    a, b = ref.wall.describe(), eng.wall.describe()
    assert a["impermeability_activations"] > 10
    # a rounding-level difference could at most flip one activation of a particle at d_min
    assert abs(a["impermeability_activations"] - b["impermeability_activations"]) <= 1
    assert b["closest_wall_approach_m"] == pytest.approx(a["closest_wall_approach_m"], abs=1e-9)
    assert np.array_equal(ref.wall_terms.contacts > 0, eng.wall_terms.contacts > 0)


@pytest.mark.parametrize("steps,overrides", [(1500, {}), (300, {"wall.density_function": "polynomial"})])
def test_engine_one_layer_3d(steps, overrides):
    """3D (floor, side walls, their edges and corners; the three-wall polynomial): 1500 steps of a
    collapsing column through its impact on the far wall (the impermeability acts 170 times,
    measured) agree to 1e-9 m (measured 5e-13 m); the activations are the same."""
    ref, eng = _reference_and_engine(_column_3d(**overrides), steps)
    dx, du, dp = _difference(ref, eng)
    assert dx < 1e-9 and du < 1e-8 and dp < 1e-8, (dx, du, dp)
    a, b = ref.wall.describe(), eng.wall.describe()
    assert a["impermeability_activations"] == b["impermeability_activations"]
    if not overrides:
        assert a["impermeability_activations"] > 10


def test_engine_initial_density_includes_the_removed_layers():
    """The engine's number density at the initial lattice (the first output) equals the reference's,
    removed layers included (they are ~20 % of n0 next to a wall)."""
    case = load_case("dambreak", COARSE)
    ref = Simulation(case, engine=False)
    ref.neighbours.build(ref.particles.x, ref.particles.kind)
    eng = Simulation(case)
    nr, ne = ref._initial_density(), eng._initial_density()
    o = eng.particles.slots_in_input_order()[: ref.particles.n_fluid]
    np.testing.assert_allclose(ne[o], nr, rtol=1e-13, atol=0)
    assert nr.min() < 0.9 * nr.max()  # free-surface particles; and the wall rows are covered:
    wall_rows = ref.particles.x[: ref.particles.n_fluid, 0] < 0.02
    assert nr[wall_rows].min() > 0.5 * nr.max()


@pytest.mark.parametrize("dim", [2, 3])
def test_near_wall_mask_is_conservative(dim):
    """The engine skips a particle's wall terms when its near-wall mask cell says no term can act
    there: at random points over the whole tank and around it, wherever the exact reach tests
    (virtual box within the table reach, any or pressure-carrying; wall element within l0 while
    facing it) pass, the mask has the bit; and (2D) it does skip the tank's interior."""
    from numba import njit

    from emps.walls.one_layer import terms as T

    @njit
    def tests(X, wf, wi, out):
        D = X.shape[0]
        for i in range(X.shape[1]):
            m = T._mask(D, i, X, wf, wi) if D == 3 else T._mask(2, i, X, wf, wi)
            a = T._near_any_box(D, i, X, wf, wi, True)
            b = T._near_any_box(D, i, X, wf, wi, False)
            c = False  # the exact test of f_imp: within l0 of an element's plane while facing it
            for e in range(wi[0, T.H_NE]):
                pd, out2 = T._element_distance(D, wf, wi, e, X[0, i], X[1, i], X[2, i] if D == 3 else 0.0)
                c = c | ((abs(pd) < T._prm(wf, wi, T.E_L0)) & (out2 == 0.0))
            out[0, i] = m
            out[1, i] = (1 if a else 0) | (2 if b else 0) | (4 if c else 0)

    case = load_case("dambreak", COARSE) if dim == 2 else _column_3d()
    sim = Simulation(case)
    wf, wi = sim.engine.wf, sim.engine.wi
    tank = np.asarray(case.geometry.tank)
    rng = np.random.default_rng(3)
    X = np.ascontiguousarray((rng.uniform(-0.2, 1.2, (200_000 if dim == 2 else 400_000, dim)) * tank).T)
    out = np.zeros((2, X.shape[1]), np.int64)
    tests(X, wf, wi, out)
    exact, mask = out[1], out[0]
    for bit in (T.MASK_ANY_BOX, T.MASK_PRESSURE_BOX, T.MASK_ELEMENT):
        assert np.all(mask[(exact & bit) != 0] & bit), bit
        assert (exact & bit).sum() > 100
    if dim == 2:  # (the small 3D tank is within reach of a wall everywhere)
        inside = np.all((X.T > 0.3 * tank) & (X.T < 0.7 * tank), axis=1)
        assert inside.sum() > 1000 and not np.any(mask[inside])
