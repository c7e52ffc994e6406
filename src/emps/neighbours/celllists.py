"""Neighbour lists of the stepper: a fixed cell grid, fluid re-sorted by cell, padded lists.

At each rebuild the active fluid particles are re-sorted by cell (counting sort, stable, so the
order is a pure function of the positions and the previous order: the same on any number of
threads), OUT particles go to the end of the fluid block; wall and dummy particles keep their
slots (moving ones, ``walls.motion``, are binned again at every build). Cells are numbered with the first axis fastest, so the cells of one row of
a neighbourhood block are consecutive in memory and so are their particles: each row of the block
is one contiguous index range.

Each particle ``i < n_list`` (fluid and wall) gets the list of every particle within ``r_list``
(Verlet list with a skin), stored padded ("ELL"): ``nbr[i * stride + m]`` for ``m < cnt[2, i]``,
in three segments: fluid neighbours ``m < cnt[0, i]``, then wall neighbours ``m < cnt[1, i]``,
then dummy neighbours (fluid rows only; wall rows keep their fluid neighbours, and their wall
neighbours only when the ``min`` or ``cmps`` gradient needs the neighbourhood minimum of P). A pass that
wants pressure carriers reads ``m < cnt[1, i]``, one that wants the fluid only ``m < cnt[0, i]``:
no per-pair test of the kind. OUT particles are never listed.

Shapes: positions ``X`` are ``[d, n]`` (structure of arrays).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from emps.particles import OUT
from emps.physics.pairs import offset


@njit(inline="always", cache=True)
def cell_of(X, i, lo, inv_h, dims):
    """Linear cell index of particle i (first axis fastest); coordinates are clamped to the grid."""
    c = 0
    for k in range(X.shape[0] - 1, -1, -1):
        ck = int(math.floor((X[k, i] - lo[k]) * inv_h))
        if ck < 0:
            ck = 0
        elif ck >= dims[k]:
            ck = dims[k] - 1
        c = c * dims[k] + ck
    return c


@njit(cache=True)
def bin_static(X, first, last, lo, inv_h, dims):
    """Counting sort of the (fixed) particles ``first..last-1`` into cells: ``(start [n_cells + 1],
    items [last - first])``, items in index order within a cell."""
    n_cells = 1
    for k in range(dims.shape[0]):
        n_cells *= dims[k]
    start = np.zeros(n_cells + 1, np.int64)
    items = np.empty(last - first, np.int64)
    bin_into(X, first, last, lo, inv_h, dims, start, items)
    return start, items


@njit(cache=True)
def bin_into(X, first, last, lo, inv_h, dims, start, items):
    """``bin_static`` into the given arrays (moving walls are binned again at every list build)."""
    n_cells = start.shape[0] - 1
    start[:] = 0
    for i in range(first, last):
        start[cell_of(X, i, lo, inv_h, dims) + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(first, last):
        c = cell_of(X, i, lo, inv_h, dims)
        items[fill[c]] = i
        fill[c] += 1


@njit(cache=True)
def sort_fluid(X, kind, nf, lo, inv_h, dims, order, start, cells):
    """Stable counting sort of the active fluid ``i < nf`` by cell; OUT particles last.

    Fills ``order`` (``new slot -> old slot``, ``[nf]``) and ``start`` (``[n_cells + 1]``, the
    first new slot of each cell); ``cells`` is scratch ``[nf]``. Returns the number of active
    fluid particles."""
    n_cells = start.shape[0] - 1
    start[:] = 0
    n_act = 0
    for i in range(nf):
        if kind[i] == OUT:
            cells[i] = -1
            continue
        c = cell_of(X, i, lo, inv_h, dims)
        cells[i] = c
        start[c + 1] += 1
        n_act += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    tail = n_act
    for i in range(nf):
        c = cells[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
        else:
            order[tail] = i
            tail += 1
    return n_act


@njit(cache=True)
def permute_columns(A, order, n, tmp):
    """``A[:, :n] = A[:, order]`` in place (A is ``[d, m]``), through ``tmp`` ``[n]``."""
    for k in range(A.shape[0]):
        for s in range(n):
            tmp[s] = A[k, order[s]]
        for s in range(n):
            A[k, s] = tmp[s]


@njit(cache=True)
def permute_vector(a, order, n, tmp):
    """``a[:n] = a[order]`` in place, through ``tmp`` (same dtype as ``a``)."""
    for s in range(n):
        tmp[s] = a[order[s]]
    for s in range(n):
        a[s] = tmp[s]


@njit(inline="always", cache=True)
def _scan_block(D, X, i, ci, dims, reach, r2max, start, items, use_items, nbr, base, m, stride):
    """Append to row i every particle of the cells within ``reach`` cells of i's cell (one block)
    closer than ``sqrt(r2max)``; ``items`` maps sorted positions to slots unless ``use_items`` is
    False (the fluid, which is stored in cell order). Returns the new row length (it may exceed
    ``stride``; then the row is incomplete and must be rebuilt with a larger stride)."""
    c0 = ci % dims[0]
    rest = ci // dims[0]
    c1 = rest % dims[1]
    c2 = rest // dims[1] if D > 2 else 0
    lo0 = max(c0 - reach, 0)
    hi0 = min(c0 + reach, dims[0] - 1)
    lo1 = max(c1 - reach, 0)
    hi1 = min(c1 + reach, dims[1] - 1)
    lo2 = max(c2 - reach, 0) if D > 2 else 0
    hi2 = min(c2 + reach, dims[2] - 1) if D > 2 else 0
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    for b2 in range(lo2, hi2 + 1):
        for b1 in range(lo1, hi1 + 1):
            row = (b2 * dims[1] + b1) * dims[0]
            for q in range(start[row + lo0], start[row + hi0 + 1]):
                j = items[q] if use_items else q
                d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
                # branch-free append (whether a candidate qualifies is unpredictable): write it at
                # the row's end, keep it by advancing m; past the stride the last slot is reused
                nbr[base + min(m, stride - 1)] = j
                m += np.int64((r2 < r2max) & (j != i))
    return m


@njit(inline="always", cache=True)
def _build_row(D, i, nf, X, lo, inv_h, dims, reach, r2max, f_start, w_start, w_items, d_start, d_items, stride, nbr, cnt,
               wall_wall):
    """Row i's list: fluid, then wall, then dummy neighbours within ``sqrt(r2max)`` (m), segment ends
    in ``cnt[0:3, i]``; wall rows skip dummies (and walls unless ``wall_wall``). Returns the row length.
    (Arrays, not the records: it runs inside a parallel loop, ``emps.stepper.state``.)"""
    ci = cell_of(X, i, lo, inv_h, dims)
    m = 0
    for c in range(3):  # fluid, wall, dummy neighbours (one inlined scan: smaller code, faster compile)
        if c == 0:
            start, items = f_start, f_start
        elif c == 1:
            start, items = w_start, w_items
        else:
            start, items = d_start, d_items
        if c == 0 or (c == 1 and (i < nf or wall_wall)) or (c == 2 and i < nf):
            m = _scan_block(D, X, i, ci, dims, reach, r2max, start, items, c > 0, nbr, i * stride, m, stride)
        cnt[c, i] = m
    return m


@njit(parallel=True, cache=True)
def _build_lists_loop(D, X, n_act, nf, n_list, lo, inv_h, dims, reach, r_list, f_start, w_start, w_items, d_start,
                      d_items, stride, nbr, cnt, wall_wall):
    """``build_lists``' parallel loop, on the arrays themselves (``emps.stepper.passes``: a parallel
    loop takes no record it writes through)."""
    r2max = r_list * r_list
    n_rows = n_act + (n_list - nf)
    longest = 0
    for r in prange(n_rows):
        i = np.int64(r) if r < n_act else np.int64(nf + r - n_act)
        m = _build_row(D, i, nf, X, lo, inv_h, dims, reach, r2max, f_start, w_start, w_items, d_start, d_items,
                       stride, nbr, cnt, wall_wall)
        longest = max(longest, m)
    for i in range(n_act, nf):
        cnt[0, i] = 0
        cnt[1, i] = 0
        cnt[2, i] = 0
    return longest


@njit(inline="always", cache=True)
def build_lists(D, X, n_act, nf, n_list, grid, lists, wall_wall):
    """Fill the padded lists (``lists``, a ``stepper.state.Lists``, on ``grid``, a
    ``stepper.state.Grid``) of the active fluid rows ``i < n_act`` and the wall rows
    ``nf <= i < n_list`` (OUT rows ``n_act <= i < nf`` get empty lists); wall rows get their wall
    neighbours only if ``wall_wall`` (the neighbourhood minimum of P needs them). ``D`` is the
    dimension (a compile-time constant of the caller). Returns the longest row; if it exceeds
    ``lists.stride`` the lists are incomplete and must be rebuilt with a larger stride."""
    return _build_lists_loop(D, X, n_act, nf, n_list, grid.lo, grid.inv_h, grid.dims, grid.reach, grid.r_list,
                             grid.f_start, grid.w_start, grid.w_items, grid.d_start, grid.d_items, lists.stride,
                             lists.nbr, lists.cnt, wall_wall)


class CellGrid:
    """A fixed grid over the domain box ``[lo, hi]`` (m) with cells of ``r_list / per_radius``;
    a particle's neighbourhood block spans ``per_radius`` cells each way."""

    def __init__(self, lo, hi, r_list: float, per_radius: int = 2):
        self.r_list = float(r_list)
        self.reach = int(per_radius)
        self.h = self.r_list / self.reach
        d = len(lo)
        margin = self.h
        self.lo = np.asarray(lo, dtype=np.float64) - margin
        span = np.asarray(hi, dtype=np.float64) + margin - self.lo
        self.dims = np.maximum(1, np.ceil(span / self.h).astype(np.int64))
        self.inv_h = 1.0 / self.h
        self.n_cells = int(np.prod(self.dims))
        self.d = d
