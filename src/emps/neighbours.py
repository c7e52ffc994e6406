"""Neighbour search: cell-linked lists and Verlet ("candidate") lists with a skin.

The report's candidate lists are Verlet lists: every particle keeps the indices of all particles
within ``r_list = re_max + skin`` of it, found through a cell-linked list of cell size ``r_list``,
and the list is rebuilt every ``interval`` steps. emps also rebuilds early when any particle has
moved more than ``skin / 2`` since the last build, so no pair that comes within ``re_max`` between
rebuilds is ever missed (two particles approaching each other cover at most ``skin`` together).

Lists are stored in compressed-row form: the neighbours of particle ``i`` are
``nbr[nbr_off[i]:nbr_off[i + 1]]`` (int32), in cell order and, within a cell, in index order, so
the lists (and every sum over them) are the same whatever the number of threads.
Only particles ``0 <= i < n_list`` (fluid and pressure-carrying wall particles) get a list; any
particle that is not ``OUT`` may appear in a list.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .particles import OUT


@njit(cache=True)
def _cell_coords(x, i, lo, inv_h, dims, out):
    d = x.shape[1]
    for k in range(d):
        c = int((x[i, k] - lo[k]) * inv_h)
        if c < 0:
            c = 0
        elif c >= dims[k]:
            c = dims[k] - 1
        out[k] = c


@njit(cache=True)
def build_cells(x, kind, cell_size):
    """Counting sort of the particles into cells of edge ``cell_size`` (m).

    Returns ``(lo, dims, cell_start, cell_items)``: the grid origin (m, ``[d]``), its size in cells
    (``[d]``), the offsets (``[n_cells + 1]``) and the particle indices sorted by cell."""
    n, d = x.shape
    lo = np.empty(d)
    hi = np.empty(d)
    for k in range(d):
        lo[k] = np.inf
        hi[k] = -np.inf
    for i in range(n):
        if kind[i] == OUT:
            continue
        for k in range(d):
            lo[k] = min(lo[k], x[i, k])
            hi[k] = max(hi[k], x[i, k])
    dims = np.empty(d, np.int64)
    n_cells = 1
    for k in range(d):
        if lo[k] > hi[k]:  # no active particle
            lo[k] = 0.0
            hi[k] = 0.0
        dims[k] = int((hi[k] - lo[k]) / cell_size) + 1
        n_cells *= dims[k]
    inv_h = 1.0 / cell_size
    cell_of = np.full(n, -1, np.int64)
    counts = np.zeros(n_cells + 1, np.int64)
    cc = np.empty(d, np.int64)
    for i in range(n):
        if kind[i] == OUT:
            continue
        _cell_coords(x, i, lo, inv_h, dims, cc)
        c = 0
        for k in range(d - 1, -1, -1):
            c = c * dims[k] + cc[k]
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(n_cells):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    items = np.empty(counts[n_cells], np.int64)
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            items[fill[c]] = i
            fill[c] += 1
    return lo, dims, counts, items


@njit(parallel=True, cache=True)
def _scan_neighbours(x, kind, n_list, r_list, lo, dims, cell_start, cell_items, nbr_off, nbr, count_only, counts):
    n, d = x.shape
    r2max = r_list * r_list
    inv_h = 1.0 / r_list
    n_off = 3**d
    for i in prange(n_list):
        if kind[i] == OUT:
            counts[i] = 0
            continue
        cc = np.empty(d, np.int64)
        _cell_coords(x, i, lo, inv_h, dims, cc)
        m = 0
        base = 0 if count_only else nbr_off[i]
        for t in range(n_off):
            c = 0
            ok = True
            tt = t
            # decode offset t into (-1, 0, 1)^d, highest dimension most significant
            stride = 1
            for k in range(d):
                stride *= 3
            for k in range(d - 1, -1, -1):
                stride //= 3
                o = (tt // stride) % 3 - 1
                ck = cc[k] + o
                if ck < 0 or ck >= dims[k]:
                    ok = False
                    break
                c = c * dims[k] + ck
            if not ok:
                continue
            for q in range(cell_start[c], cell_start[c + 1]):
                j = cell_items[q]
                if j == i:
                    continue
                r2 = 0.0
                for k in range(d):
                    dx = x[j, k] - x[i, k]
                    r2 += dx * dx
                if r2 < r2max:
                    if not count_only:
                        nbr[base + m] = j
                    m += 1
        counts[i] = m


def build_verlet(x: np.ndarray, kind: np.ndarray, n_list: int, r_list: float):
    """Verlet lists of radius ``r_list`` (m) for particles ``0..n_list-1``.

    Returns ``(nbr_off [n_list + 1] int64, nbr [n_pairs] int32)``."""
    lo, dims, cell_start, cell_items = build_cells(x, kind, r_list)
    counts = np.zeros(n_list, np.int64)
    dummy_off = np.zeros(1, np.int64)
    dummy_nbr = np.zeros(1, np.int32)
    _scan_neighbours(x, kind, n_list, r_list, lo, dims, cell_start, cell_items, dummy_off, dummy_nbr, True, counts)
    nbr_off = np.zeros(n_list + 1, np.int64)
    np.cumsum(counts, out=nbr_off[1:])
    nbr = np.empty(nbr_off[-1], np.int32)
    _scan_neighbours(x, kind, n_list, r_list, lo, dims, cell_start, cell_items, nbr_off, nbr, False, counts)
    return nbr_off, nbr


@njit(parallel=True, cache=True)
def max_displacement(x, x_ref, n_moving):
    """Largest distance (m) any of the first ``n_moving`` particles moved since ``x_ref``."""
    d = x.shape[1]
    disp = np.empty(n_moving)
    for i in prange(n_moving):
        s = 0.0
        for k in range(d):
            dx = x[i, k] - x_ref[i, k]
            s += dx * dx
        disp[i] = s
    if n_moving == 0:
        return 0.0
    return np.sqrt(disp.max())


def brute_force_pairs(x: np.ndarray, kind: np.ndarray, n_list: int, radius: float) -> list[set[int]]:
    """Reference neighbour sets by direct O(N^2) distances (tests only)."""
    active = kind != OUT
    out = []
    for i in range(n_list):
        if not active[i]:
            out.append(set())
            continue
        r = np.sqrt(((x - x[i]) ** 2).sum(axis=1))
        sel = np.nonzero((r < radius) & active)[0]
        out.append(set(int(j) for j in sel if j != i))
    return out


class NeighbourList:
    """Verlet lists with skin and rebuild policy (every ``interval`` steps or when needed).

    Attributes ``nbr_off`` and ``nbr`` are the current lists; ``builds`` counts all builds and
    ``early_builds`` those forced by displacement before ``interval`` steps had passed."""

    def __init__(self, radius: float, skin: float, interval: int, n_list: int, n_moving: int):
        self.radius = radius
        self.skin = skin
        self.interval = interval
        self.n_list = n_list
        self.n_moving = n_moving
        self.builds = 0
        self.early_builds = 0
        self.steps_since = 0
        self.x_ref = None
        self.nbr_off = None
        self.nbr = None

    def build(self, x: np.ndarray, kind: np.ndarray) -> None:
        self.nbr_off, self.nbr = build_verlet(x, kind, self.n_list, self.radius + self.skin)
        self.x_ref = x[: self.n_moving].copy()
        self.builds += 1
        self.steps_since = 0

    def ensure(self, x: np.ndarray, kind: np.ndarray, new_step: bool) -> None:
        """Rebuild if the interval is reached (at a new step) or any particle moved > skin/2."""
        if self.nbr is None:
            self.build(x, kind)
            return
        if new_step:
            self.steps_since += 1
            if self.steps_since >= self.interval:
                self.build(x, kind)
                return
        if max_displacement(x, self.x_ref, self.n_moving) > 0.5 * self.skin:
            self.early_builds += 1
            self.build(x, kind)
