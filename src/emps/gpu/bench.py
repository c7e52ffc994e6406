"""The memory traffic of a GPU step and the GPU's peak bandwidth (``emps bench --device cuda``).

A step is gather-bound: each pass streams its particles' own entries and walks their neighbour
lists. ``step_bytes`` counts the bytes a step must move through the GPU's memory at the least:
every per-particle array a pass reads or writes, once per pass (8 bytes a value), and every list
entry a pass walks, once (4 bytes), the lists' build amortised over the steps between builds.
The neighbours' own values (``X[j]``, ``P[j]``, ...) are taken to come from the cache (the fluid
is sorted by cell, so a block's neighbours are mostly the same particles): the estimate is a lower
bound of the traffic, and bandwidth = bytes x steps per second a lower bound of the bandwidth
used. Against the peak (memory clock x bus width x 2) it says how close the step is to the
physical limit of a gather-bound step.
"""

from __future__ import annotations

import numpy as np



def step_bytes(eng) -> dict:
    """Estimated least memory traffic of one step of the GPU engine ``eng`` (bytes, by pass)."""
    prm, D = eng.prm, eng.d
    nf, n_list = eng.nf, eng.n_list
    cnt = np.asarray(eng.state_arrays()["engine_cnt"], dtype=np.int64)  # (copied back from the GPU)
    n_act = eng.n_act
    fluid, walls = cnt[:, :n_act], cnt[:, nf:n_list]
    f1, f2 = int(fluid[1].sum()), int(fluid[2].sum())
    w0, w1 = int(walls[0].sum()), int(walls[1].sum())
    per = {
        "predict": 4 * f1 + 8 * n_act * 5 * D,  # lists (fluid + wall); X, U, Xref in, X2, U2 out
        "density": 4 * f2 + 8 * n_act * (2 * D + 3 + D),  # lists (all); X2, U2 in; N, P, DU out
        "walls": 4 * w0 + 8 * (n_list - nf) * (D + 1),
        "correct": 4 * f1 + 8 * n_act * (5 * D + 2),  # X2, U2, Xref, P, Pmin in; X, U out
    }
    if eng._dynamic:
        per["collide"] = 4 * f1 + 8 * n_act * (2 * D + 1 + D)
    if eng._smooth:
        per["smooth"] = 4 * f1 + 8 * n_act * (D + 3)
    if eng._pmin:
        per["pmin"] = 4 * (f1 + w1) + 8 * (n_act + n_list - nf) * (D + 2)
    if eng._shifting:
        per["shift"] = 4 * f2 + 8 * n_act * (4 * D + 1)
    if eng._continuity:
        per["commit_density"] = 8 * n_act * 2
    # a rebuild: the sort permutes every per-particle array (read and write) and writes the lists
    interval = max(1, int(prm.interval))
    rebuild = 8 * nf * 2 * (5 * D + 6) + 4 * int(cnt[2, :n_list].sum()) + 4 * 3 * n_list
    per["lists (amortised)"] = rebuild // interval
    return per


def peak_bandwidth() -> tuple[str, float]:
    """(GPU name, peak memory bandwidth in bytes/s: memory clock x bus width x 2), NaN if unknown."""
    from numba import cuda

    dev = cuda.get_current_device()
    name = getattr(dev, "name", "numba's CUDA simulator")
    name = name.decode() if isinstance(name, bytes) else str(name)
    try:
        clock_khz = float(dev.MEMORY_CLOCK_RATE)
        bus_bits = float(dev.GLOBAL_MEMORY_BUS_WIDTH)
        return name, 2.0 * clock_khz * 1e3 * bus_bits / 8.0
    except Exception:  # (an attribute the driver does not report)
        return name, float("nan")


def bandwidth(eng, particle_steps_per_s: float) -> dict:
    """The bench's GPU columns: bytes per particle-step, achieved and peak GB/s, their ratio."""
    per = step_bytes(eng)
    total = float(sum(per.values()))
    n = eng.p.n_total - eng.p.n_out
    steps_per_s = particle_steps_per_s / max(n, 1)
    name, peak = peak_bandwidth()
    achieved = total * steps_per_s
    return {"gpu": name, "bytes_per_particle_step": total / max(n, 1), "achieved_GB_s": achieved / 1e9,
            "peak_GB_s": peak / 1e9, "peak_fraction": achieved / peak if peak == peak else float("nan"),
            "bytes_by_pass": per}
