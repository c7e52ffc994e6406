"""Same case, 1 and 2 threads: bit-identical state (gather-style kernels, deterministic counting
sort of the fluid, fixed list order)."""

import math

import numba
import numpy as np
import pytest

from emps import Simulation, load_case


def _run(threads):
    numba.set_num_threads(threads)
    try:
        sim = Simulation(load_case("dambreak", {"resolution.l0": 0.024, "output.vtu": False,
                                                "output.snapshots": False}))
        sim.advance_engine(math.inf, max_steps=300)  # through the first collisions (near step 281)
        return sim
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_one_and_two_threads_bit_identical():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 threads")
    a, b = _run(1), _run(2)
    p, q = a.particles, b.particles
    assert np.array_equal(p.ids, q.ids)  # the same re-sorting
    assert np.array_equal(p.x, q.x)
    assert np.array_equal(p.u, q.u)
    assert np.array_equal(p.pressure, q.pressure)
    assert np.array_equal(p.number_density, q.number_density)
    assert a.t == b.t and a.umax == b.umax
    assert np.abs(p.u).max() > 0.1  # the flow really moved
    assert not np.array_equal(p.ids, np.arange(len(p.ids)))  # and the fluid was re-sorted
