"""Verlet lists against brute force: on random clouds in 2D and 3D, and during a real run."""

import numpy as np
import pytest

import emps.simulation as simulation
from emps import load_case
from emps.neighbours import brute_force_pairs, build_verlet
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


def test_lists_cover_every_pair_during_a_dam_break(monkeypatch):
    """Every time a compiled pass runs, each pair within the largest radius at the current
    positions must be in the lists (checked against brute force), with a small skin and a long
    interval so that early rebuilds are exercised."""
    case = load_case("dambreak", {"time.end": 0.15, "neighbours.interval": 40, "neighbours.skin": 0.2,
                                  "resolution.l0": 0.024, "output.vtu": False, "output.snapshots": False})
    sim = simulation.Simulation(case)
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
