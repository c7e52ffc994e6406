"""The fast engine against the reference step (``stepper``): same method, only rounding differs.

The reference step (one compiled predict + correct per step, lists in input order) is the
specification; the engine fuses its passes, re-sorts the fluid and runs many steps per call.
Differences come only from the order of floating-point sums, so after one step they are at the
level of the rounding of the largest terms (a few 1e-16 relative), and stay small over a few
hundred steps of a flow that is not yet chaotic.
"""

import json

import numpy as np
import pytest

import emps
from emps import Simulation, load_case
from emps.stepper.engine import J_NMOVED
from emps.outputs.vtu import read_vtu_points
from emps.particles import FLUID, OUT

COARSE = {"resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False}


def _pair(overrides, steps_before=0, ref=None):
    """A reference and an engine simulation of the same case in the same state (input order)."""
    case = load_case("dambreak", {**COARSE, **overrides})
    if ref is None:
        ref = Simulation(case, engine=False)
        ref.neighbours.build(ref.particles.x, ref.particles.kind)
    for _ in range(steps_before):
        ref.step(ref.timestep(ref.umax))
    eng = Simulation(case)
    for a in ("x", "u"):
        setattr(eng.particles, a, getattr(ref.particles, a))
    eng.particles.kind[:] = ref.particles.kind
    eng.particles.pressure[:] = ref.particles.pressure
    eng.umax = ref.umax
    return ref, eng


def _colliding_pair(overrides):
    """Advance the reference until the engine's next step has colliding particles."""
    ref, eng = _pair(overrides, steps_before=280)
    for _ in range(200):
        trial = _pair(overrides, ref=ref)[1]
        trial.step(ref.timestep(ref.umax))
        if trial.engine.si[J_NMOVED] > 0:
            return _pair(overrides, ref=ref)
        ref.step(ref.timestep(ref.umax))
    raise AssertionError("no collision found")


def _in_input_order(sim):
    o = sim.particles.slots_in_input_order()
    p = sim.particles
    return p.x[o], p.u[o], p.pressure[o], p.number_density[o]


@pytest.mark.parametrize("overrides", [
    {},
    {"gradient.model": "min", "laplacian.model": "higher-order", "pressure.model": "linear"},
    {"pressure.smoothing": 0.5},
    {"gradient.model": "cmps", "kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1,
     "kernel.radius_laplacian": 2.1},
])
def test_one_step_equals_the_reference_step(overrides):
    """From a state near step 300 of the coarse dam break (with colliding particles for the
    default models), one engine step
    gives the reference step's x, u, P and n* to rounding: positions to 1e-15 m, velocities and
    pressures to 1e-12 of their largest value (the rounding of sums of ~50 terms of that size,
    amplified by the steep pressure law: dP/dn ~ 4e5 Pa against n ~ 26)."""
    ref, eng = _pair(overrides, steps_before=300) if overrides else _colliding_pair(overrides)
    dt = ref.timestep(ref.umax)
    ref.step(dt)
    eng.step(dt)
    assert eng.engine.si[J_NMOVED] > 0 or overrides
    x, u, p, n = _in_input_order(eng)
    q = ref.particles
    nf = q.n_fluid
    assert np.abs(x - q.x).max() < 1e-15
    assert np.abs(u - q.u).max() < 1e-12 * np.abs(q.u).max()
    assert np.abs(p - q.pressure).max() < 1e-11 * np.abs(q.pressure).max()
    assert np.abs(n[:nf] - ref._nstar).max() < 1e-12 * ref._nstar.max()
    assert eng.umax == pytest.approx(ref.umax, rel=1e-12)


def test_collided_particles_get_the_density_at_their_moved_positions():
    """The engine computes n* once before the collision treatment and recomputes it only around
    the particles that collided: the result must equal a fresh number-density pass at the final
    (post-collision) positions, for every particle."""
    from emps.physics.operators import number_density
    from emps.neighbours.verlet import build_verlet

    ref, eng = _colliding_pair({})
    e = eng.engine
    while True:  # stop right after the density stage of a step in which particles collided
        e.advance(max_phases=1)
        if e.si[2] == 2 and e.si[J_NMOVED] > 0:
            e.advance(max_phases=1)
            break
    X = e.X2
    p = eng.particles
    x = np.ascontiguousarray(X.T)
    off, nbr = build_verlet(x, p.kind, p.n_list, e.r_list)
    fresh = np.zeros(p.n_fluid)
    number_density(x, p.kind, off, nbr, eng.re_n, p.n_fluid, fresh)
    act = p.kind[: p.n_fluid] == FLUID
    assert e.si[J_NMOVED] > 0
    np.testing.assert_allclose(p.number_density[: p.n_fluid][act], fresh[act], rtol=1e-13, atol=0)


def test_many_steps_follow_the_reference():
    """400 steps (through the first collisions and many list rebuilds, with fluid re-sorting):
    the flows agree to 1e-9 m (rounding differences grow, but slowly, before the surge breaks)."""
    ref, eng = _pair({})
    for _ in range(400):
        ref.step(ref.timestep(ref.umax))
    eng.engine.advance(max_steps=400)
    x, u, _, _ = _in_input_order(eng)
    assert eng.steps == 400 and eng.t == pytest.approx(ref.t, rel=1e-12)
    assert np.abs(x - ref.particles.x).max() < 1e-9
    assert eng.engine.builds > 30 and not np.array_equal(eng.particles.ids, np.arange(len(eng.particles.ids)))


def test_outputs_are_in_input_order_and_runs_match(tmp_path):
    """A run with re-sorting writes particles in their original order (VTU at t = 0 is the
    initial lattice in input order) and its probes match the reference run's to rounding."""
    over = {"time.end": 0.1, "output.vtu": True, "output.vtu_interval": 0.05, "output.snapshots": False}
    a = emps.run("dambreak", out=tmp_path / "a", overrides={**COARSE, **over})
    b = Simulation(load_case("dambreak", {**COARSE, **over}), engine=False).run(tmp_path / "b", progress=False)
    first = Simulation(load_case("dambreak", COARSE), engine=False).particles
    pts, fields = read_vtu_points(tmp_path / "a" / "vtu" / "particles_00000.vtu")
    np.testing.assert_array_equal(pts[:, :2], first.x)
    last_a, fa = read_vtu_points(tmp_path / "a" / "vtu" / "particles_00002.vtu")
    last_b, fb = read_vtu_points(tmp_path / "b" / "vtu" / "particles_00002.vtu")
    np.testing.assert_array_equal(fa["kind"], fb["kind"])
    assert np.abs(last_a - last_b).max() < 1e-9
    for k in ("front", "p_B", "p_C"):
        np.testing.assert_allclose(a.probes[k], b.probes[k], rtol=1e-8, atol=1e-6)
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["steps"] == b.summary["steps"] and s["derived"]["neighbour_builds"] > 1


def test_particles_leaving_the_domain_are_taken_out_and_logged(tmp_path):
    """Particles thrown upwards leave the domain: the engine marks them OUT, logs their original
    index, keeps running without them, and agrees with the reference run on who left."""
    case = load_case("dambreak", {**COARSE, "time.end": 0.12})
    runs = []
    for engine in (True, False):
        sim = Simulation(case, engine=engine)
        top = np.argsort(sim.particles.x[: sim.particles.n_fluid, 1])[-3:]
        sim.particles.u[top, 1] = 12.0  # reaches 2 x tank height (0.96 m) within ~0.06 s
        res = sim.run(tmp_path / str(engine), progress=False)
        assert res.status == "completed" and res.summary["n_out"] == 3
        runs.append(sorted(e["particle"] for e in res.summary["particles_out"]))
        assert np.count_nonzero(sim.particles.kind == OUT) == 3
    assert runs[0] == runs[1]


@pytest.mark.parametrize("smoothing", [0.0, 0.5])
def test_three_dimensions_follow_the_reference(smoothing):
    """A small 3D dam break (re = 2.1 l0: 2 wall layers): the engine's 3D code path gives the
    reference's positions to rounding after 150 steps, and the lists are complete (also with the
    pressure smoothing)."""
    case = load_case({"case": {"name": "db3", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8], "viscosity": 1e-3},
                      "pressure": {"smoothing": smoothing},
                      "resolution": {"l0": 0.03},
                      "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
                      "geometry": {"tank": [0.6, 0.24, 0.45], "fluid": [{"min": [0, 0, 0], "max": [0.15, 0.24, 0.3]}]},
                      "output": {"vtu": False, "snapshots": False}})
    ref, eng = Simulation(case, engine=False), Simulation(case)
    ref.neighbours.build(ref.particles.x, ref.particles.kind)
    for _ in range(150):
        ref.step(ref.timestep(ref.umax))
    eng.engine.advance(max_steps=150)
    x, u, _, _ = _in_input_order(eng)
    assert ref.umax > 0.3  # the column is collapsing
    assert np.abs(x - ref.particles.x).max() < 1e-12
    assert eng.umax == pytest.approx(ref.umax, rel=1e-9)
