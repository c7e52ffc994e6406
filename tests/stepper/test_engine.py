"""The compiled engine against the NumPy oracle of the step (tests/oracle.py): same method, only
rounding differs.

The oracle is the specification (brute force over all pairs, serial, particle-major); the engine
fuses its passes, re-sorts the fluid by cell, keeps padded Verlet lists and runs many steps per
call. Both compute the same sums in a different order (the engine's vectorised, reassociated
sums, neighbours in cell order, the wall segment of the Laplacian as -u_i sum w; the oracle's
NumPy reductions), so one step agrees to the rounding of those sums, and a few hundred steps of a
flow that is not yet chaotic stay within a few orders of magnitude of it.

Tolerances (one step from the same state):

- positions 1e-15 m: coordinates are <= 1 m (an ulp is 1.1e-16 m) and a step changes them by
  ~1e-4 m, so the rounding of the increments is far below the rounding of x itself;
- velocities 1e-12 of the largest speed: each component is a sum of ~50 pair terms plus gravity,
  rounded to ~1e-16 relative each, with some cancellation (observed ~5e-16);
- pressures 1e-11 of the largest pressure: P(n) is steep (dP/dn ~ 4e5 Pa per unit of n, n ~ 26),
  so a rounding of n of ~3e-15 moves P by ~1e-9 Pa against P_max ~ 1e3 Pa (observed ~2e-14);
- number density 1e-13 relative: a sum of ~50 positive terms (observed ~3e-16).

A wrong constant, a missed pair or a wrong segment changes these by many orders of magnitude more
(a missed neighbour at re/2 alone changes n by 1, 4 % of n0).
"""

import json
import math

import numpy as np
import pytest

import oracle
from emps import Simulation, load_case
from emps.outputs.vtu import read_vtu_points
from emps.particles import FLUID, OUT

# the report's collision (the built-in dam break ships the dynamic one; it has its own tests below)
COARSE = {"resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False, "collision.model": "fixed"}
X_TOL = 1e-15  # m
U_TOL = 1e-12  # of the largest speed
P_TOL = 1e-11  # of the largest pressure
N_TOL = 1e-13  # relative


def _state(sim):
    """x, u, kind (copies) in input order: the oracle's input."""
    p = sim.particles
    o = p.slots_in_input_order()
    return p.x[o].copy(), p.u[o].copy(), p.kind[o].copy()


def _compare(sim, ref, label=""):
    """The engine's state after a step against the oracle's ``Step`` ``ref`` (input order)."""
    p = sim.particles
    o = p.slots_in_input_order()
    nf, nl = p.n_fluid, p.n_list
    fluid = ref.number_density[:nf] > 0
    assert np.abs(p.x[o] - ref.x).max() < X_TOL, label
    assert np.abs(p.u[o] - ref.u).max() < U_TOL * np.abs(ref.u).max(), label
    # fluid and wall pressures (the walls' are the carried averages of the fluid's)
    assert np.abs(p.pressure[o][:nl] - ref.pressure[:nl]).max() < P_TOL * ref.pressure.max(), label
    assert ref.pressure[nf:nl].max() > 0, label  # wall pressures were really compared
    n = p.number_density[o][:nf]
    assert np.abs(n[fluid] - ref.number_density[:nf][fluid]).max() < N_TOL * ref.number_density.max(), label
    assert sim.umax == pytest.approx(ref.umax, rel=U_TOL), label


def _engine_collided(sim):
    """Original indices of the particles the engine's last step moved by collisions."""
    e = sim.engine
    nf = sim.particles.n_fluid
    return set(sim.particles.ids[np.nonzero(e.fields.moved[:nf])[0]].tolist()) if e.clock["n_moved"][0] else set()


@pytest.mark.parametrize("overrides,need_collision", [
    ({}, True),
    ({"gradient.model": "min", "laplacian.model": "higher-order", "pressure.model": "linear"}, True),
    ({"pressure.smoothing": 0.5}, False),
    ({"gradient.model": "cmps", "kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1,
      "kernel.radius_laplacian": 2.1}, True),
])
def test_one_step_equals_the_oracle(overrides, need_collision):
    """From the engine's own state after 280 steps of the coarse dam break (the surge is about to
    hit the far wall), the next step that has colliding particles (or step 400 if none does)
    gives the oracle's x, u, P (fluid and wall), n and |u|max to rounding (module docstring),
    the same colliding particles, and the time step of the rule. The last set has dummy
    particles (re_n > re_grad = re_lap)."""
    sim = Simulation(load_case("dambreak", {**COARSE, **overrides}))
    sim.advance_engine(math.inf, max_steps=280)
    prm = sim.params
    for _ in range(120):
        x, u, kind = _state(sim)
        umax = sim.umax
        sim.advance_engine(math.inf, max_steps=1)
        if sim.engine.clock["n_moved"][0] > 0:
            break
    assert sim.engine.clock["n_moved"][0] > 0 or not need_collision
    dt = sim.engine.dt
    assert dt == pytest.approx(oracle.time_step(prm, umax), rel=1e-15)  # the rule; umax is the engine's own
    ref = oracle.step(x, u, kind, prm, dt)
    _compare(sim, ref, str(overrides))
    assert _engine_collided(sim) == set(np.nonzero(ref.collided)[0].tolist())
    assert ref.collided.any() or not need_collision


def test_one_step_at_the_wall_equals_the_oracle():
    """The wall terms that a flow step rarely exercises, from a state set up for them (20 steps into
    the coarse dam break, then two fluid particles of the left column changed, the lists rebuilt):
    particle A is thrown at the wall (0.6 l0 in one step) and collides with the wall particle facing
    it (the whole normal velocity reflected, not half as against fluid); particle B is put 0.3 l0
    from a wall particle, moving away from it (no collision), so that at x** the pair is closer than
    the 0.5 l0 floor of the wall-pressure average. One engine step gives the oracle's step to
    rounding (module docstring), with A as the only colliding particle."""
    sim = Simulation(load_case("dambreak", COARSE))
    sim.advance_engine(math.inf, max_steps=20)
    p, prm = sim.particles, sim.params
    l0 = prm.l0
    dt = oracle.time_step(prm, sim.umax)
    fluid = np.nonzero(p.kind == FLUID)[0]
    a = fluid[np.argmin(np.hypot(p.x[fluid, 0] - 0.5 * l0, p.x[fluid, 1] - 0.2))]
    b = fluid[np.argmin(np.hypot(p.x[fluid, 0] - 0.5 * l0, p.x[fluid, 1] - 0.3))]
    walls = np.arange(p.n_fluid, p.n_list)
    wb = walls[np.argmin(np.hypot(p.x[walls, 0] + 0.5 * l0, p.x[walls, 1] - p.x[b, 1]))]
    p.u[a] = (-0.6 * l0 / dt, 0.0)
    p.x[b] = p.x[wb] + (0.3 * l0, 0.0)
    p.u[b] = (0.1, 0.0)
    ida, idb, idw = p.ids[a], p.ids[b], p.ids[wb]
    sim.engine.rebuild()  # the positions were changed outside the engine
    x, u, kind = _state(sim)
    sim.step(dt)
    ref = oracle.step(x, u, kind, prm, dt)
    _compare(sim, ref, "wall")
    assert _engine_collided(sim) == set(np.nonzero(ref.collided)[0].tolist()) == {ida}
    assert np.linalg.norm(ref.x_star[idb] - ref.x_star[idw]) < prm.floor  # the floor was in use
    assert ref.pressure[idw] > 0


def test_many_steps_follow_the_oracle():
    """300 steps from rest (through the first collisions near step 281 and ~25 list rebuilds with
    fluid re-sorting), engine and oracle each choosing dt from their own |u|max: the flows agree to
    1e-12 m and 1e-10 of the largest speed. Observed: 4e-16 m and 3e-14 m/s; rounding differences
    grow slowly before the surge breaks, and the bound keeps three to four orders of margin while
    any real difference of the method (1e-6 m after one step for a 1 % change of a coefficient)
    is far above it."""
    sim = Simulation(load_case("dambreak", COARSE))
    x, u, kind = _state(sim)
    ref, t = oracle.run(x, u, kind, sim.params, 300)
    sim.advance_engine(math.inf, max_steps=300)
    xe, ue, _ = _state(sim)
    assert sim.steps == 300 and sim.t == pytest.approx(t, rel=1e-12)
    assert np.abs(xe - ref.x).max() < 1e-12
    assert np.abs(ue - ref.u).max() < 1e-10 * np.abs(ref.u).max()
    assert sim.umax == pytest.approx(ref.umax, rel=1e-10)
    assert ref.umax > 1.0  # the surge is running
    assert sim.engine.builds > 20 and not np.array_equal(sim.particles.ids, np.arange(len(sim.particles.ids)))


def test_collided_particles_get_the_density_at_their_moved_positions():
    """The engine computes n once before the collision treatment and recomputes it only around
    the particles that collided: paused right after that recomputation, every fluid particle's n
    must equal a brute-force number density (eq 5, oracle) at the moved positions x** (engine's
    second buffer). Rounding only: sums of ~50 positive terms, 1e-13 relative."""
    sim = Simulation(load_case("dambreak", COARSE))
    sim.advance_engine(math.inf, max_steps=275)
    e = sim.engine
    for _ in range(4 * 200):  # stop right after the density stage of a step in which particles collided
        e.advance(max_phases=1)
        if e.clock["phase"][0] == 2 and e.clock["n_moved"][0] > 0:
            e.advance(max_phases=1)  # the recomputation around the moved particles
            break
    assert e.clock["n_moved"][0] > 0 and e.clock["phase"][0] == 3
    p = sim.particles
    x = np.ascontiguousarray(e.fields.x2.T)
    fresh = oracle.number_density(x, p.kind, sim.params.re_density)
    act = p.kind[: p.n_fluid] == FLUID
    # the collisions really changed some densities: x** differs from x* of the moved particles
    moved = np.nonzero(e.fields.moved[: p.n_fluid])[0]
    assert len(moved) > 0 and np.abs(e.fields.du[:, moved]).max() > 0
    np.testing.assert_allclose(p.number_density[: p.n_fluid][act], fresh[: p.n_fluid][act], rtol=1e-13, atol=0)


def test_outputs_are_in_input_order(tmp_path):
    """A run with re-sorting writes particles in their original order: the VTU at t = 0 (written
    after the first list build has already re-sorted the fluid by cell) is the initial lattice in
    input order, the last one the final state mapped back through ``ids``; both bit for bit (VTU
    stores float64)."""
    over = {"time.end": 0.1, "output.vtu": True, "output.vtu_interval": 0.05}
    case = load_case("dambreak", {**COARSE, **over})
    first = Simulation(case).particles  # never stepped: slots are the input order
    sim = Simulation(case)
    res = sim.run(tmp_path / "a", progress=False)
    assert res.status == "completed"
    p = sim.particles
    assert not np.array_equal(p.ids, np.arange(p.n_total))  # the fluid was re-sorted
    pts, fields = read_vtu_points(tmp_path / "a" / "vtu" / "particles_00000.vtu")
    np.testing.assert_array_equal(pts[:, :2], first.x.astype(pts.dtype))
    np.testing.assert_array_equal(fields["kind"], first.kind)
    last, fl = read_vtu_points(tmp_path / "a" / "vtu" / "particles_00002.vtu")
    o = p.slots_in_input_order()
    np.testing.assert_array_equal(last[:, :2], p.x[o])
    np.testing.assert_array_equal(fl["pressure"], p.pressure[o])
    np.testing.assert_array_equal(fl["velocity"][:, :2], p.u[o])
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["steps"] == sim.steps and s["derived"]["neighbour_builds"] > 1


def test_particles_leaving_the_domain_are_taken_out_and_logged(tmp_path):
    """Three particles thrown upwards leave the domain (they reach 2 x the tank height, 0.96 m,
    within ~0.06 s): the engine marks exactly them OUT, logs their original indices, and keeps
    running without them to the end time."""
    case = load_case("dambreak", {**COARSE, "time.end": 0.12})
    sim = Simulation(case)
    top = np.argsort(sim.particles.x[: sim.particles.n_fluid, 1])[-3:]  # slots = input order before any step
    sim.particles.u[top, 1] = 12.0
    res = sim.run(tmp_path / "out", progress=False)
    assert res.status == "completed" and res.summary["n_out"] == 3
    assert sorted(e["particle"] for e in res.summary["particles_out"]) == sorted(top.tolist())
    p = sim.particles
    gone = p.ids[np.nonzero(p.kind == OUT)[0]]
    assert sorted(gone.tolist()) == sorted(top.tolist())
    assert sim.t == pytest.approx(0.12, rel=1e-12)
    assert np.all(np.isfinite(p.x[p.kind == FLUID]))


@pytest.mark.parametrize("smoothing", [0.0, 0.5])
def test_three_dimensions_follow_the_oracle(smoothing):
    """A small 3D dam break (re = 2.1 l0: 2 wall layers, 200 fluid particles), the engine's 3D code
    path: each of its first 60 steps, from the engine's own state, gives the oracle's step to
    rounding (module docstring), while the column collapses (more and more moving neighbours,
    several list rebuilds with re-sorting). Also with the pressure smoothing."""
    case = load_case({"case": {"name": "db3", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8], "viscosity": 1e-3},
                      "pressure": {"smoothing": smoothing},
                      "resolution": {"l0": 0.03},
                      "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
                      "geometry": {"tank": [0.36, 0.15, 0.3], "fluid": [{"min": [0, 0, 0], "max": [0.15, 0.15, 0.24]}]},
                      "output": {"vtu": False, "snapshots": False}})
    sim = Simulation(case)
    prm = sim.params
    for k in range(60):
        x, u, kind = _state(sim)
        sim.advance_engine(math.inf, max_steps=1)
        dt = sim.engine.dt
        _compare(sim, oracle.step(x, u, kind, prm, dt), f"step {k + 1}")
    assert sim.umax > 0.25  # the column is collapsing
    assert sim.engine.builds > 3 and not np.array_equal(sim.particles.ids, np.arange(sim.particles.n_total))


@pytest.mark.parametrize("overrides", [
    {"density.model": "continuity", "pressure.model": "linear", "surface.model": "none", "density.diffusion": 1.0},
    {"surface.model": "asymmetry"},
    {"collision.model": "dynamic", "collision.range": 0.8, "collision.background": 0.1},
    {"density.model": "continuity", "pressure.model": "hyperbolic", "collision.model": "dynamic",
     "collision.range": 0.8, "surface.model": "asymmetry", "collision.background_min": 50.0},
    {"shifting.model": "fickian", "shifting.coefficient": 0.05},
    {"shifting.model": "fickian", "density.model": "continuity", "pressure.model": "linear", "surface.model": "none"},
])
def test_the_enhanced_models_follow_the_oracle(overrides):
    """The continuity density (with diffusion), the asymmetry free surface, the dynamic
    collision and particle shifting, one at a time and together: from the engine's state 280 steps into the coarse dam
    break (the surge near the far wall), the next step gives the oracle's x, u, P, n and |u|max to
    rounding (tolerances of the module docstring), the same particles moved by the collision, and
    20 steps later still agrees to 1e-12 m."""
    sim = Simulation(load_case("dambreak", {**COARSE, **overrides}))
    sim.advance_engine(math.inf, max_steps=280)
    prm = sim.params
    p = sim.particles
    x, u, kind = _state(sim)
    o = p.slots_in_input_order()
    n_state, p_last = p.number_density[o].copy(), p.pressure[o].copy()
    umax = sim.umax
    sim.advance_engine(math.inf, max_steps=1)
    dt = sim.engine.dt
    assert dt == pytest.approx(oracle.time_step(prm, umax), rel=1e-15)
    ref = oracle.step(x, u, kind, prm, dt, n_state=n_state, p_last=p_last)
    _compare(sim, ref, str(overrides))
    assert _engine_collided(sim) == set(np.nonzero(ref.collided)[0].tolist())
    if overrides.get("collision.model") == "dynamic":
        assert ref.collided.any()
    x, u, kind = _state(sim)
    n_state, p_last = p.number_density[o].copy(), p.pressure[o].copy()
    ref, _ = oracle.run(x, u, kind, prm, 20, umax=sim.umax, n_state=n_state, p_last=p_last)
    sim.advance_engine(math.inf, max_steps=20)
    assert np.abs(_state(sim)[0] - ref.x).max() < 1e-12


@pytest.mark.parametrize("overrides", [
    {},
    {"density.model": "continuity", "collision.model": "dynamic", "collision.range": 0.8},
])
def test_wall_velocities_enter_as_the_oracle_says(overrides):
    """Wall particles of a moving part carry its velocity (``walls.motion``) into the viscous
    term, the collisions and the continuity divergence: with the floor sliding at 0.5 m/s under the
    coarse dam break (280 steps in), the next step gives the oracle's state, which reads each wall
    particle's own velocity."""
    sim = Simulation(load_case("dambreak", {**COARSE, **overrides}))
    sim.advance_engine(math.inf, max_steps=280)
    p = sim.particles
    floor = p.n_fluid + np.nonzero(sim.wall.part == 0)[0]
    p.u[floor, 0] = 0.5
    p.u[floor, 1] = -0.05
    sim.engine.fields.u2[:, floor] = p.ut[:, floor]
    prm = sim.params
    x, u, kind = _state(sim)
    o = p.slots_in_input_order()
    n_state, p_last = p.number_density[o].copy(), p.pressure[o].copy()
    sim.advance_engine(math.inf, max_steps=1)
    ref = oracle.step(x, u, kind, prm, sim.engine.dt, n_state=n_state, p_last=p_last)
    _compare(sim, ref, str(overrides))
    still = oracle.step(x, np.where(np.arange(len(u))[:, None] >= p.n_fluid, 0.0, u), kind, prm,
                        sim.engine.dt, n_state=n_state, p_last=p_last)
    assert np.abs(still.u - ref.u).max() > 1e-6  # (the floor's velocity does change the step)


def test_continuity_starts_hydrostatic_and_a_still_tank_stays_still():
    """The continuity model's initial state is the fluid at rest under gravity: P = rho g (top +
    l0/2 - y) per column and n = n(P). A coarse still tank then moves by less than 0.03 m/s after
    200 steps (1.5 % of sqrt(g h); observed 0.022), while the summation model, which starts from
    P(n0) = 0 and compresses under its weight, runs at more than 0.1 m/s (observed 0.31)."""
    over = {"resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False, "pressure.model": "linear",
            "density.model": "continuity", "surface.model": "none", "density.diffusion": 1.0, "shifting.model": "none"}
    sim = Simulation(load_case("hydrostatic", over))
    p = sim.particles
    nf = p.n_fluid
    top = p.x[:nf, 1].max() + 0.5 * sim.l0
    rho_g = sim.params.density * float(np.linalg.norm(sim.params.g))
    np.testing.assert_allclose(p.pressure[:nf], rho_g * (top - p.x[:nf, 1]), rtol=1e-12)
    np.testing.assert_allclose(sim.params.pressure.state(p.number_density[:nf]), p.pressure[:nf], rtol=1e-9)
    sim.advance_engine(math.inf, max_steps=200)
    assert sim.umax < 0.03
    over.update({"density.model": "summation", "surface.model": "number-density"})
    del over["density.diffusion"]  # (a key of the continuity model)
    summation = Simulation(load_case("hydrostatic", over))
    summation.advance_engine(math.inf, max_steps=200)
    assert summation.umax > 0.1
