"""The time stepper of emps: the state, buffers and lists of a run around the compiled driver.

``Engine`` owns what the compiled step works on besides the particles (the second buffer of
positions and velocities, the lists, the cell grid, the state arrays) and calls the driver
(``emps.stepper.driver.advance``) specialised for the run's dimension and wall model
(``compiled``): a case compiles only its own branch of the code, once, and numba caches it.

Positions and velocities are structure-of-arrays ``[d, n]`` (``Particles.xt`` / ``ut``); the fluid
is re-sorted by cell at list rebuilds (``Particles.ids`` keeps each slot's original index; outputs
are written in that order).
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numba
import numpy as np
from numba import njit

from emps.neighbours.celllists import CellGrid, bin_static
from emps.particles import OUT
from emps.physics.density import DENSITY_SUMMATION
from emps.physics.kernel import lattice_offsets
from emps.stepper import driver, passes
from emps.stepper.driver import J_BUILDS, J_EARLY, J_NACT, J_PHASE, J_SINCE, J_STEPS, N_SI, N_ST, REBUILD, S_DTMIN, S_T, S_UMAX
from emps.stepper.params import step_params
from emps.walls.motion import NO_MOTION, mark_moving_built, place_moving
from emps.walls.multilayer import NO_WALL_PARAMS


@lru_cache(maxsize=None)
def compiled(D: int, W: int):
    """The driver and the density pass for dimension ``D`` and wall model code ``W``: closures
    that pass them to the compiled code as constants (numba literals), so that only that branch
    and that wall model's terms are compiled. Cached on disk per (D, W) like any compiled
    function (numba keys a closure on its constants)."""

    @njit(cache=True, nogil=True)
    def advance(X, U, X2, U2, Xref, kind, N, P, Pmin, PS, DU, moved, outflag, mlist, aff, alist, ids,
                nbr, cnt, stride, prm, st, si, wf, wi, wp, grid, mv, t_stop, max_steps, dt_given, max_phases):
        """``driver.advance`` with D and W as constants."""
        return driver.advance(D, W, X, U, X2, U2, Xref, kind, N, P, Pmin, PS, DU, moved, outflag, mlist, aff, alist,
                              ids, nbr, cnt, stride, prm, st, si, wf, wi, wp, grid, mv, t_stop, max_steps, dt_given,
                              max_phases)

    @njit(cache=True)
    def density_rows(X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp):
        """``passes.density_rows`` with D and W as constants."""
        passes.density_rows(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp)

    @njit(cache=True)
    def resort(X, U, X2, U2, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, stride, prm, si, grid, mv, early):
        """``driver.resort`` with D as a constant."""
        return driver.resort(D, X, U, X2, U2, DU, Xref, kind, N, P, ids, moved, mlist, nbr, cnt, stride, prm, si,
                             grid, mv, early)

    return advance, density_rows, resort


def cache_is_cold(D: int, W: int) -> bool:
    """True when numba's disk cache holds no compiled driver for dimension ``D`` and wall code ``W``
    yet, so that the first run of that kind will compile (say so at once); False when it may (or
    when numba's cache layout is unknown)."""
    try:
        return not Path(compiled(D, W)[0]._cache._cache_file._index_path).exists()
    except AttributeError:
        return False


class Engine:
    """The stepper of one run: works on ``particles`` in place (``xt``, ``ut``, ``kind``,
    ``pressure``, ``number_density``, ``ids``), with the run's ``RunParameters`` ``params`` and
    its wall model ``wall`` (``code``, and ``engine_data()`` for a model with terms) and its moving
    walls ``moving`` (``walls.motion.MovingWalls``; None: none). Moving particles are put where
    their parts are at the start (t = 0) before anything is binned."""

    def __init__(self, particles, params, wall, cells_per_radius: int = 2, moving=None):
        # Parallel kernels called from compiled code (the driver) need numba's threads started,
        # which only a call from Python does: get_num_threads() starts them.
        numba.get_num_threads()
        p = particles
        self.p = p
        self.params = params
        self.wall = wall
        d, n = p.xt.shape
        nf = p.n_fluid
        self.d, self.n, self.nf, self.n_list = d, n, nf, p.n_list
        self.r_list = params.re_max + params.skin
        self.grid = CellGrid(np.asarray(params.lo), np.asarray(params.hi), self.r_list, cells_per_radius)
        g = self.grid
        self.moving = moving
        self.mv = moving.engine if moving is not None else NO_MOTION(d)
        place_moving(d, p.xt, p.ut, self.mv, 0.0, nf)
        mark_moving_built(p.xt, self.mv)
        self.w_start, self.w_items = bin_static(p.xt, nf, p.n_list, g.lo, g.inv_h, g.dims)
        self.d_start, self.d_items = bin_static(p.xt, p.n_list, n, g.lo, g.inv_h, g.dims)
        self.f_start = np.zeros(g.n_cells + 1, np.int64)
        self.order = np.zeros(nf, np.int64)
        self._cells = np.zeros(nf, np.int64)
        self._tmp_f = np.zeros(nf)
        self._tmp_i = np.zeros(nf, np.int64)
        self._tmp_b = np.zeros(nf, np.int8)
        self.X2 = p.xt.copy()
        self.U2 = p.ut.copy()
        self.Xref = np.zeros((d, nf))
        self.DU = np.zeros((d + 1, nf))  #: collision velocity changes (rows :d), continuity's dn/dt (row d)
        self.moved = np.zeros(nf, np.int8)
        self.outflag = np.zeros(nf, np.int8)
        self.aff = np.zeros(nf, np.int8)
        self.mlist = np.zeros(nf, np.int64)
        self.alist = np.zeros(nf, np.int64)
        self.pmin = np.zeros(n)
        self.ps = np.zeros(nf)  # pressure smoothing
        # list stride: lattice neighbours within r_list, with room for compression
        n_lat = len(lattice_offsets(self.r_list / params.l0, d))
        self.stride = int(1.3 * n_lat) + 8
        self.nbr = np.zeros(self.n_list * self.stride, np.int32)
        self.cnt = np.zeros((3, self.n_list), np.int32)
        self.chunk_rows: int | None = None  #: rows per dynamically scheduled chunk (0: static; None: n_fluid / 4 threads)
        # Wall-model data (emps.walls.hooks): arrays wf, wi and the named constants wp. A model
        # without terms gets small zero arrays and an empty record: its hooks do not read them.
        if hasattr(wall, "engine_data"):
            self.wf, self.wi, self.wp = wall.engine_data(params, nf)
        else:
            self.wf, self.wi, self.wp = np.zeros((8, 8)), np.zeros((2, 32), np.int64), NO_WALL_PARAMS
        self.prm = step_params(params, self.grid, nf, p.n_list, self.r_list)
        self._advance, self._density_rows, self._resort = compiled(d, wall.code)
        self.st = np.zeros(N_ST)
        self.si = np.zeros(N_SI, np.int64)
        self.reset_clock()
        self.lists_valid = False

    def cache_is_cold(self) -> bool:
        """``cache_is_cold`` for this run's kind."""
        return cache_is_cold(self.d, self.wall.code)

    def reset_clock(self) -> None:
        self.st[:] = 0.0
        self.st[S_DTMIN] = math.inf
        self.si[:] = 0
        self.si[J_NACT] = int(np.count_nonzero(self.p.kind[: self.nf] != OUT))

    # -- lists ----------------------------------------------------------------------------------
    def _state_buffers(self):
        p = self.p
        return (p.xt, p.ut) if self.si[J_PHASE] == 0 else (self.X2, self.U2)

    def rebuild(self, early: bool = False) -> None:
        """Re-sort the fluid by cell (every per-particle array alike) and rebuild the lists at the
        positions of the current stage (the driver does this itself, without Python, unless a list
        row outgrew the stride: then the stride grows here)."""
        p = self.p
        X, U = self._state_buffers()
        X2, U2 = (self.X2, self.U2) if X is p.xt else (p.xt, p.ut)
        while not self._resort(X, U, X2, U2, self.DU, self.Xref, p.kind, p.number_density, p.pressure, p.ids,
                               self.moved, self.mlist, self.nbr, self.cnt, self.stride, self.prm, self.si,
                               self._grid(), self.mv, early):
            longest = int(self.cnt[2, : self.n_list].max())
            self.stride = int(1.2 * longest) + 8
            self.nbr = np.zeros(self.n_list * self.stride, np.int32)
            self.si[J_BUILDS] -= 1
            self.si[J_EARLY] -= int(early)
        self.lists_valid = True

    def _grid(self):
        g = self.grid
        return (g.lo, g.dims, self.f_start, self.w_start, self.w_items, self.d_start, self.d_items, self.order,
                self._cells, self._tmp_f, self._tmp_i, self._tmp_b)

    @property
    def builds(self) -> int:
        return int(self.si[J_BUILDS])

    @property
    def early_builds(self) -> int:
        return int(self.si[J_EARLY])

    # -- running --------------------------------------------------------------------------------
    def advance(self, t_stop: float = math.inf, max_steps: int = 2**62, dt: float = 0.0, max_phases: int = 0) -> int:
        """Run the compiled driver until it needs Python; returns the reason (``driver.REASONS``).
        Rebuilds are done here; the caller handles ``LEFT_DOMAIN`` (log; then call ``rebuild``),
        ``UNSTABLE``, ``STOP`` and ``PAUSE``."""
        p = self.p
        if not self.lists_valid:
            self.rebuild()
        s0 = self.si[J_STEPS]
        while True:
            left = max_steps - (self.si[J_STEPS] - s0)
            # Dynamic scheduling in chunks of rows: a thread whose core is busy with another
            # process then does less of the work instead of holding the others up at the end of
            # every region. Results do not depend on it (each row is computed by one thread, the
            # reductions are max and integer sums).
            threads = numba.get_num_threads()
            chunk = self.chunk_rows if self.chunk_rows is not None else max(32, self.nf // (4 * threads))
            previous = numba.set_parallel_chunksize(chunk if threads > 1 else 0)
            try:
                reason = self._advance(p.xt, p.ut, self.X2, self.U2, self.Xref, p.kind, p.number_density, p.pressure,
                                       self.pmin, self.ps, self.DU, self.moved, self.outflag, self.mlist, self.aff,
                                       self.alist, p.ids, self.nbr, self.cnt, self.stride, self.prm, self.st, self.si,
                                       self.wf, self.wi, self.wp, self._grid(), self.mv, float(t_stop), int(left),
                                       float(dt), int(max_phases))
            finally:
                numba.set_parallel_chunksize(previous)
            if reason == REBUILD:
                early = not (self.si[J_PHASE] == 0 and self.si[J_SINCE] >= self.prm.interval)
                self.rebuild(early=early)
                if max_phases:
                    return REBUILD
                continue
            return reason

    @property
    def t(self) -> float:
        return float(self.st[S_T])

    @property
    def steps(self) -> int:
        return int(self.si[J_STEPS])

    @property
    def umax(self) -> float:
        return float(self.st[S_UMAX])

    def number_density(self) -> np.ndarray:
        """The summation number density (eq 5) of the fluid at the current positions
        (``[n_fluid]``, 0 for OUT); pressures and the state are left as they are."""
        p = self.p
        if not self.lists_valid:
            self.rebuild()
        n_act = int(self.si[J_NACT])
        rows = np.arange(n_act, dtype=np.int64)
        X, U = self._state_buffers()
        N = np.zeros(self.n)
        P = p.pressure.copy()
        DU = self.DU.copy()
        prm = self.prm._replace(density_model=DENSITY_SUMMATION)
        self._density_rows(X, U, N, P, DU, self.moved, self.nbr, self.cnt, self.stride, rows, n_act, prm, 0.0,
                           self.wf, self.wi, self.wp)
        return N[: self.nf]
