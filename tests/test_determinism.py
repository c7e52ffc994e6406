"""Same case, 1 and 2 threads: bit-identical state (gather-style kernels, fixed list order)."""

import numba
import numpy as np

from emps import Simulation, load_case


def _run(threads):
    numba.set_num_threads(threads)
    try:
        sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024}))
        sim.neighbours.build(sim.particles.x, sim.particles.kind)
        for _ in range(200):
            sim.step(sim.timestep(sim.umax))
        return sim.particles
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_one_and_two_threads_bit_identical():
    if numba.config.NUMBA_NUM_THREADS < 2:
        import pytest

        pytest.skip("needs 2 threads")
    a, b = _run(1), _run(2)
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.u, b.u)
    assert np.array_equal(a.pressure, b.pressure)
    assert np.abs(a.u).max() > 0.1  # the flow really moved
