"""How much two threads of this machine slow each other down, whatever emps does.

On a virtual machine the two "cores" may share a physical core or its caches with each other or
with other tenants, and that changes from minute to minute. ``emps bench`` measures it before the
configurations, so that a 2-thread speed-up can be read against what the host allows:

each thread runs the *same* work, a loop of gathers from a 1 MiB table (random indices, the table
in every core's L2 cache, like the engine's neighbour loops), first on one thread alone, then on
two threads at once. With two independent cores both take the same time (efficiency 1.0); when
the threads compete for a core, its caches or memory, two threads take longer (efficiency
t_1 / t_2 < 1), and no parallel code can run faster than ``2 x efficiency`` on two threads.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit, prange

TABLE = 1 << 17  #: doubles (1 MiB): fits one core's L2 (2 MiB on the development machine)
GATHERS = 1 << 16  #: random indices per pass


@njit(cache=True)
def _gather_sum(a, idx, passes):
    """``passes`` times the sum of ``a[idx]``: a gather loop like the passes' neighbour loops."""
    s = 0.0
    for _ in range(passes):
        for k in range(idx.size):
            s += a[idx[k]]
    return s


@njit(parallel=True, cache=True)
def _each_thread(a, idx, passes, out):
    """Every slot of ``out`` does the same work (one slot per thread)."""
    for t in prange(out.size):
        out[t] = _gather_sum(a, idx, passes)


def efficiency(threads: int = 2, rounds: int = 9, passes: int = 400, seed: int = 0) -> dict:
    """Per round: time of one thread alone over time of ``threads`` threads each doing the same
    work (both taken alternately, so that a slow spell of the host hits both). Needs
    ``numba.config.NUMBA_NUM_THREADS >= threads``. Returns the median, min and max over the rounds
    and the round values."""
    import numba

    rng = np.random.default_rng(seed)
    a = rng.random(TABLE)
    idx = rng.integers(0, TABLE, GATHERS).astype(np.int32)
    out = np.zeros(threads)
    previous = numba.get_num_threads()
    values = []
    try:
        numba.set_num_threads(threads)
        _each_thread(a, idx, 1, out)  # compile or load, start the threads
        for _ in range(rounds):
            t = []
            for n in (1, threads):
                numba.set_num_threads(n)
                t0 = time.perf_counter()
                _each_thread(a, idx, passes, out[:n])
                t.append(time.perf_counter() - t0)
            values.append(t[0] / t[1])
    finally:
        numba.set_num_threads(previous)
    return {"threads": threads, "median": float(np.median(values)), "min": float(min(values)),
            "max": float(max(values)), "rounds": [round(v, 3) for v in values],
            "what": f"time of 1 thread / time of {threads} threads each doing the same gather loop "
                    f"(1.0: independent cores; a gather-bound loop gains at most {threads} x this from "
                    f"{threads} threads)"}
