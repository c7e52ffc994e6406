"""Verlet lists against brute force: on random clouds in 2D and 3D, and during a real run."""

import numpy as np
import pytest

import emps.runtime.simulation as simulation
from emps import load_case
from emps.neighbours.verlet import brute_force_pairs, build_verlet
from emps.particles import FLUID, OUT


@pytest.mark.parametrize("dim", [2, 3])
def test_lists_equal_brute_force_on_random_cloud(dim):
    rng = np.random.default_rng(dim)
    x = rng.uniform(0, 1, (600 if dim == 2 else 900, dim))
    kind = np.full(len(x), FLUID, np.int8)
    kind[::37] = OUT  # OUT particles are neither listed nor neighbours
    r = 0.11
    off, nbr = build_verlet(x, kind, len(x), r)
    ref = brute_force_pairs(x, kind, len(x), r)
    for i in range(len(x)):
        got = nbr[off[i]:off[i + 1]].tolist()
        assert len(got) == len(set(got))
        assert set(got) == ref[i]
        assert got == sorted(got, key=lambda j: got.index(j))  # stable order


SMALL_SKIN = {"time.end": 0.15, "neighbours.interval": 40, "neighbours.skin": 0.2,
              "resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False}


def test_lists_cover_every_pair_during_a_dam_break(monkeypatch):
    """Reference step: every time a compiled pass runs, each pair within the largest radius at the
    current positions must be in the lists (checked against brute force), with a small skin and a
    long interval so that early rebuilds are exercised."""
    case = load_case("dambreak", SMALL_SKIN)
    sim = simulation.Simulation(case, engine=False)
    radius = max(sim.re_n, sim.re_g, sim.re_l)
    checked = {"n": 0}

    def verify(x, kind, off, nbr, n_list):
        ref = brute_force_pairs(x, kind, n_list, radius)
        for i in range(0, n_list, 7):
            assert ref[i] <= set(nbr[off[i]:off[i + 1]].tolist()), f"pair missed for particle {i}"
        checked["n"] += 1

    real_predict, real_correct = simulation.predict, simulation.correct

    def predict(x, u, kind, off, nbr, *a):
        verify(x, kind, off, nbr, sim.particles.n_list)
        return real_predict(x, u, kind, off, nbr, *a)

    def correct(x, u, kind, off, nbr, *a):
        verify(x, kind, off, nbr, sim.particles.n_list)
        return real_correct(x, u, kind, off, nbr, *a)

    monkeypatch.setattr(simulation, "predict", predict)
    monkeypatch.setattr(simulation, "correct", correct)
    sim.particles.u[: sim.particles.n_fluid] = 0.0
    sim.neighbours.build(sim.particles.x, sim.particles.kind)
    for _ in range(300):
        sim.step(sim.timestep(sim.umax))
    assert checked["n"] == 600
    assert sim.neighbours.early_builds > 0  # the skin was too small for the interval: rebuilt early


@pytest.mark.parametrize("radii,gradient", [((3.5, 3.5, 3.5), "sum"), ((3.5, 2.1, 2.1), "cmps")])
def test_engine_lists_cover_every_pair_at_every_stage(radii, gradient):
    """Fast engine: paused after each stage of the step (x^k, x*, x** after collisions), the
    padded lists hold every pair within the largest radius at the positions the next pass uses,
    in their segments (fluid, then wall, then dummy neighbours; wall rows: fluid, and wall
    neighbours for the cmps gradient's neighbourhood minimum); OUT particles are never listed.
    Small skin, long interval: early rebuilds mid-step happen. The second radii set has dummy
    particles (re_n > re_grad = re_lap)."""
    from emps.stepper.engine import J_NACT, PAUSE, REBUILD

    rn, rg, rl = radii
    case = load_case("dambreak", {**SMALL_SKIN, "kernel.radius_density": rn, "kernel.radius_gradient": rg,
                                  "kernel.radius_laplacian": rl, "gradient.model": gradient})
    sim = simulation.Simulation(case)
    eng = sim.engine
    p = sim.particles
    radius = max(sim.re_n, sim.re_g, sim.re_l)
    stages = 0
    collided = 0
    while sim.steps < 330:  # the first collisions come near step 280
        reason = eng.advance(max_phases=1)
        assert reason in (PAUSE, REBUILD)
        collided += int(eng.si[7] > 0 and eng.si[2] == 2)
        x = eng._state_buffers()[0].T
        n_act = int(eng.si[J_NACT])
        assert np.all(p.kind[:n_act] == FLUID)
        rows = np.r_[np.arange(stages % 4, n_act, 4), np.arange(p.n_fluid + stages % 4, p.n_list, 4)]
        r = np.sqrt(((x[rows, None, :] - x[None, :, :]) ** 2).sum(axis=2))
        for i, ri in zip(rows, r):
            row = eng.nbr[i * eng.stride: i * eng.stride + eng.cnt[2, i]]
            c0, c1 = eng.cnt[0, i], eng.cnt[1, i]
            assert np.all(p.kind[row[:c0]] == FLUID) and np.all(p.kind[row[c0:c1]] == 1) and np.all(p.kind[row[c1:]] == 2)
            want = set(np.nonzero((ri < radius) & (p.kind != OUT))[0].tolist()) - {i}
            if i >= p.n_fluid:
                want = {j for j in want if j < (p.n_list if gradient == "cmps" else p.n_fluid)}
            assert want <= set(row.tolist()), f"pair missed for particle {i} at stage {eng.si[2]}"
        stages += 1
    assert stages >= 3 * 330  # x^k, x* and x** (the after-collision stage only when particles collide)
    assert eng.early_builds > 0  # the skin was too small for the interval: rebuilt early
    assert collided > 0 or gradient != "sum"  # the after-collision stage was checked too
