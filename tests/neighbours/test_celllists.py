"""The engine's padded cell lists (``emps.neighbours.celllists``) against brute force
(``oracle.brute_force_pairs``): exactly every pair within r_list at the positions of the last
build, in its segment, in 2D and 3D, at t = 0 and after many rebuilds with re-sorting; and, at
every stage of the step between rebuilds, every pair within the largest radius (the skin's
guarantee).

Lists are built at ``r2 < r_list^2`` in the engine and in NumPy from the same coordinates; a pair
within 1e-12 relative of r_list (the lattice has pairs at exactly 4 l0 = r_list for re = 3.5 l0
and skin 0.5 l0) may fall either way by rounding, so exactness is asserted outside that band."""

import math

import numpy as np
import pytest

from emps import Simulation, load_case
from emps.particles import DUMMY, FLUID, OUT, WALL
from emps.stepper.control import PAUSE, REBUILD
from oracle import brute_force_pairs, check_lists_exact as _check_exact, list_segments as _rows

COARSE = {"resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False}
SMALL_SKIN = {**COARSE, "neighbours.interval": 40, "neighbours.skin": 0.2}
CASE_3D = {"case": {"name": "db3", "dim": 3}, "fluid": {"gravity": [0.0, 0.0, -9.8], "viscosity": 1e-3},
           "resolution": {"l0": 0.03},
           "kernel": {"radius_density": 3.5, "radius_gradient": 2.1, "radius_laplacian": 2.1},
           "geometry": {"tank": [0.36, 0.15, 0.3], "fluid": [{"min": [0, 0, 0], "max": [0.15, 0.15, 0.24]}]},
           "output": {"vtu": False, "snapshots": False}}


@pytest.mark.parametrize("case,over,steps", [
    ("dambreak", {}, 0),
    ("dambreak", {"gradient.model": "cmps", "kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1,
                  "kernel.radius_laplacian": 2.1}, 300),
    ("dambreak", {}, 400),
    (CASE_3D, {}, 0),
    (CASE_3D, {"gradient.model": "min"}, 150),
])
def test_lists_equal_brute_force_within_r_list(case, over, steps):
    """At t = 0 and after ``steps`` steps (many rebuilds, the fluid re-sorted by cell), in 2D and
    3D, with and without dummy particles and wall-wall lists (cmps / min): the lists are exactly
    the brute-force pairs within r_list at the build positions (outside the rounding band)."""
    sim = Simulation(load_case(case, {**COARSE, **over} if case == "dambreak" else over))
    if steps:
        sim.advance_engine(math.inf, max_steps=steps)
    else:
        sim.engine.rebuild()
    assert _check_exact(sim) > 0
    if steps:
        assert sim.engine.builds > 5 and not np.array_equal(sim.particles.ids, np.arange(sim.particles.n_total))
    if sim.particles.n_dummy:
        assert any(len(_rows(sim.engine, i)[2]) for i in range(sim.particles.n_fluid))


def test_particles_out_are_never_listed():
    """Particles that left the domain (OUT) have empty rows and appear in no list: three thrown
    out of the tank, then the lists are checked against brute force over the rest."""
    sim = Simulation(load_case("dambreak", {**COARSE, "time.end": 0.1}))
    top = np.argsort(sim.particles.x[: sim.particles.n_fluid, 1])[-3:]
    sim.particles.u[top, 1] = 12.0
    sim.advance_engine(0.1)
    assert sim.particles.n_out == 3
    assert _check_exact(sim) > 0


@pytest.mark.parametrize("radii,gradient", [((3.5, 3.5, 3.5), "sum"), ((3.5, 2.1, 2.1), "cmps")])
def test_engine_lists_cover_every_pair_at_every_stage(radii, gradient):
    """Paused after each stage of the step (x^k, x*, x** after collisions), the padded lists hold
    every pair within the largest radius at the positions the next pass uses, in their segments
    (fluid, then wall, then dummy neighbours; wall rows: fluid, and wall neighbours for the cmps
    gradient's neighbourhood minimum); OUT particles are never listed. Small skin, long interval:
    early rebuilds mid-step happen. The second radii set has dummy particles (re_n > re_grad =
    re_lap)."""
    rn, rg, rl = radii
    case = load_case("dambreak", {**SMALL_SKIN, "kernel.radius_density": rn, "kernel.radius_gradient": rg,
                                  "kernel.radius_laplacian": rl, "gradient.model": gradient})
    sim = Simulation(case)
    eng = sim.engine
    p = sim.particles
    radius = sim.params.re_max
    stages = 0
    collided = 0
    while sim.steps < 330:  # the first collisions come near step 280
        reason = eng.advance(max_phases=1)
        assert reason in (PAUSE, REBUILD)
        collided += int(eng.clock["n_moved"][0] > 0 and eng.clock["phase"][0] == 2)
        x = eng.stage_positions().T
        n_act = eng.n_act
        assert np.all(p.kind[:n_act] == FLUID)
        rows = np.r_[np.arange(stages % 4, n_act, 4), np.arange(p.n_fluid + stages % 4, p.n_list, 4)]
        r = np.sqrt(((x[rows, None, :] - x[None, :, :]) ** 2).sum(axis=2))
        for i, ri in zip(rows, r):
            row = eng.nbr[i * eng.stride: i * eng.stride + eng.cnt[2, i]]
            c0, c1 = eng.cnt[0, i], eng.cnt[1, i]
            assert np.all(p.kind[row[:c0]] == FLUID) and np.all(p.kind[row[c0:c1]] == WALL)
            assert np.all(p.kind[row[c1:]] == DUMMY)
            want = set(np.nonzero((ri < radius) & (p.kind != OUT))[0].tolist()) - {i}
            if i >= p.n_fluid:
                want = {j for j in want if j < (p.n_list if gradient == "cmps" else p.n_fluid)}
            assert want <= set(row.tolist()), f"pair missed for particle {i} at stage {eng.clock['phase'][0]}"
        stages += 1
    assert stages >= 3 * 330  # x^k, x* and x** (the after-collision stage only when particles collide)
    assert eng.early_builds > 0  # the skin was too small for the interval: rebuilt early
    assert collided > 0 or gradient != "sum"  # the after-collision stage was checked too
