"""The time stepper of emps: the state, buffers and lists of a run around the compiled driver.

``Engine`` owns what the compiled step works on besides the particles (the second buffer of
positions and velocities, the lists, the cell grid, the clock), as the named records of
``emps.stepper.state``, and calls the driver (``emps.stepper.driver.advance``) specialised for the
run's dimension and wall model (``compiled``): a case compiles only its own branch of the code,
once, and numba caches it.

Its interface is what the run (``emps.runtime``) uses, and all it uses: ``advance``, ``rebuild``,
the clock (``t``, ``steps``, ``umax``, ``dt``, ``dt_min``, ``dt_max``, ``clamped``, ``builds``,
``early_builds``), ``left_domain`` (the particles that left in the last step),
``number_density``, and for checkpoints ``state_arrays`` / ``restore_state``.

Positions and velocities are structure-of-arrays ``[d, n]`` (``Particles.xt`` / ``ut``); the fluid
is re-sorted by cell at list rebuilds (``Particles.ids`` keeps each slot's original index; outputs
are written in that order).
"""

from __future__ import annotations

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
from emps.stepper.control import REBUILD
from emps.stepper.params import step_params
from emps.stepper.state import Fields, Grid, Lists, Request, StepState, Work, clock_arrays, new_clock, set_clock
from emps.walls.hooks import TermData, no_term_data
from emps.walls.motion import NO_MOTION, mark_moving_built, place_moving
from emps.walls.particles import NO_WALL_PARAMS


@lru_cache(maxsize=None)
def compiled(D: int, W: int):
    """The driver, the density of chosen rows and the re-sort for dimension ``D`` and wall model
    code ``W``: closures that pass them to the compiled code as constants (numba literals), so that
    only that branch and that wall model's terms are compiled. Cached on disk per (D, W) like any
    compiled function (numba keys a closure on its constants)."""

    @njit(cache=True, nogil=True)
    def advance(s, prm, req):
        """``driver.advance`` with D and W as constants."""
        return driver.advance(D, W, s, prm, req)

    @njit(cache=True)
    def density_rows(f, lists, rows, n_rows, prm, dt, wall):
        """``passes.density_rows`` with D and W as constants."""
        passes.density_rows(D, W, f, lists, rows, n_rows, prm, dt, wall)

    @njit(cache=True)
    def resort(s, at_x2, early, prm):
        """``driver.resort`` with D as a constant."""
        return driver.resort(D, s, at_x2, early, prm)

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
    their parts are at the start (t = 0) before anything is binned.

    The state by name: ``fields`` (``Fields``), ``work``, ``lists``, ``grid``, ``clock``, ``term_data``,
    ``motion`` (``emps.stepper.state``); ``prm`` the ``StepParams``."""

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
        cg = CellGrid(np.asarray(params.lo), np.asarray(params.hi), self.r_list, cells_per_radius)
        self.cell_grid = cg
        self.motion = moving.engine if moving is not None else NO_MOTION(d)
        place_moving(d, p.xt, p.ut, self.motion, 0.0, nf)
        mark_moving_built(p.xt, self.motion)
        w_start, w_items = bin_static(p.xt, nf, p.n_list, cg.lo, cg.inv_h, cg.dims)
        d_start, d_items = bin_static(p.xt, p.n_list, n, cg.lo, cg.inv_h, cg.dims)
        self.grid = Grid(cg.lo, cg.dims, float(cg.inv_h), int(cg.reach), float(cg.r_list),
                         np.zeros(cg.n_cells + 1, np.int64), w_start, w_items, d_start, d_items,
                         np.zeros(nf, np.int64), np.zeros(nf, np.int64), np.zeros(nf), np.zeros(nf, np.int64),
                         np.zeros(nf, np.int8))
        self.fields = Fields(
            x=p.xt, u=p.ut, x2=p.xt.copy(), u2=p.ut.copy(), xref=np.zeros((d, nf)), kind=p.kind,
            n=p.number_density, p=p.pressure, pmin=np.zeros(n), ps=np.zeros(nf), du=np.zeros((d + 1, nf)),
            moved=np.zeros(nf, np.int8), outflag=np.zeros(nf, np.int8), ids=p.ids)
        self.work = Work(np.zeros(nf, np.int64), np.zeros(nf, np.int8), np.zeros(nf, np.int64))
        # list stride: lattice neighbours within r_list, with room for compression
        n_lat = len(lattice_offsets(self.r_list / params.l0, d))
        self._new_lists(int(1.3 * n_lat) + 8)
        # Wall-model data (emps.walls.hooks): arrays wf, wi and the named constants wp.
        if hasattr(wall, "engine_data"):
            self.term_data = TermData(*wall.engine_data(params, nf))
        else:
            self.term_data = no_term_data(NO_WALL_PARAMS)
        self.prm = step_params(params, cg, nf, p.n_list, self.r_list)
        self._advance, self._density_rows, self._resort = compiled(d, wall.code)
        self.clock = new_clock()
        self.reset_clock()
        self.lists_valid = False

    def cache_is_cold(self) -> bool:
        """``cache_is_cold`` for this run's kind."""
        return cache_is_cold(self.d, self.wall.code)

    def reset_clock(self) -> None:
        """The clock at t = 0, every active fluid particle counted."""
        self.clock[0] = new_clock()[0]
        self.clock["n_act"] = int(np.count_nonzero(self.p.kind[: self.nf] != OUT))

    def state(self) -> StepState:
        """The records the driver works on."""
        return StepState(self.fields, self.work, self.lists, self.grid, self.clock, self.term_data, self.motion)

    # -- the clock --------------------------------------------------------------------------------
    def _c(self, name: str):
        return self.clock[name][0]

    t = property(lambda self: float(self._c("t")), doc="s, the time")
    dt = property(lambda self: float(self._c("dt")), doc="s, the time step of the last step")
    umax = property(lambda self: float(self._c("umax")), doc="m/s, the largest fluid speed of the last step")
    dt_min = property(lambda self: float(self._c("dt_min")),
                      doc="s, the smallest step (steps shortened to land on t_stop left out; inf before one)")
    dt_max = property(lambda self: float(self._c("dt_max")), doc="s, the largest step")
    steps = property(lambda self: int(self._c("steps")), doc="steps done")
    n_act = property(lambda self: int(self._c("n_act")), doc="active fluid particles")
    clamped = property(lambda self: bool(self._c("clamped")), doc="the last step was shortened to land on t_stop")
    steps_since = property(lambda self: int(self._c("since")), doc="steps since the last list build")
    builds = property(lambda self: int(self._c("builds")), doc="neighbour-list builds")
    early_builds = property(lambda self: int(self._c("early")), doc="list builds before they were due")

    # -- lists ----------------------------------------------------------------------------------
    def _new_lists(self, stride: int) -> None:
        self.lists = Lists(np.zeros(self.n_list * stride, np.int32), np.zeros((3, self.n_list), np.int32), stride)

    @property
    def stride(self) -> int:
        return self.lists.stride

    @property
    def nbr(self) -> np.ndarray:
        return self.lists.nbr

    @property
    def cnt(self) -> np.ndarray:
        return self.lists.cnt

    def resize_lists(self, stride: int) -> None:
        """New empty lists of row length ``stride`` (they are built at the next ``rebuild``)."""
        self._new_lists(int(stride))
        self.lists_valid = False

    def stage_positions(self) -> np.ndarray:
        """The positions ``[d, n]`` of the stage the step is at (x^k between steps, else x* / x**):
        the ones the lists were last built or checked at."""
        return self.fields.x2 if self._at_x2() else self.fields.x

    def _at_x2(self) -> bool:
        """True when the current stage's positions are in the second buffer (a step under way)."""
        return int(self._c("phase")) != 0

    def rebuild(self, early: bool = False) -> None:
        """Re-sort the fluid by cell (every per-particle array alike) and rebuild the lists at the
        positions of the current stage (the driver does this itself, without Python, unless a list
        row outgrew the stride: then the stride grows here)."""
        while not self._resort(self.state(), self._at_x2(), early, self.prm):
            longest = int(self.lists.cnt[2, : self.n_list].max())
            self._new_lists(int(1.2 * longest) + 8)
            self.clock["builds"] -= 1
            self.clock["early"] -= int(early)
        self.lists_valid = True

    # -- running --------------------------------------------------------------------------------
    def advance(self, t_stop: float = np.inf, max_steps: int = 2**62, dt: float = 0.0, max_phases: int = 0) -> int:
        """Run the compiled driver until it needs Python; returns the reason (``control.REASONS``).
        Rebuilds are done here; the caller handles ``LEFT_DOMAIN`` (log; then call ``rebuild``),
        ``UNSTABLE``, ``STOP`` and ``PAUSE``."""
        if not self.lists_valid:
            self.rebuild()
        s0 = self.steps
        while True:
            left = max_steps - (self.steps - s0)
            # Dynamic scheduling in chunks of rows: a thread whose core is busy with another
            # process then does less of the work instead of holding the others up at the end of
            # every region. Results do not depend on it (each row is computed by one thread, the
            # reductions are max and integer sums).
            threads = numba.get_num_threads()
            previous = numba.set_parallel_chunksize(max(32, self.nf // (4 * threads)) if threads > 1 else 0)
            try:
                reason = self._advance(self.state(), self.prm,
                                       Request(float(t_stop), int(left), float(dt), int(max_phases)))
            finally:
                numba.set_parallel_chunksize(previous)
            if reason == REBUILD:
                early = not (int(self._c("phase")) == 0 and int(self._c("since")) >= self.prm.interval)
                self.rebuild(early=early)
                if max_phases:
                    return REBUILD
                continue
            return reason

    def left_domain(self) -> np.ndarray:
        """The fluid slots that left the domain in the last step."""
        return np.nonzero(self.fields.outflag[: self.n_act])[0]

    def number_density(self) -> np.ndarray:
        """The summation number density (eq 5) of the fluid at the current positions
        (``[n_fluid]``, 0 for OUT); pressures and the state are left as they are."""
        if not self.lists_valid:
            self.rebuild()
        n_act = self.n_act
        rows = np.arange(n_act, dtype=np.int64)
        f = self.fields
        if not self._at_x2():  # (the pass reads the second buffer)
            f = f._replace(x=f.x2, u=f.u2, x2=f.x, u2=f.u)
        N = np.zeros(self.n)
        f = f._replace(n=N, p=self.p.pressure.copy(), du=f.du.copy())
        prm = self.prm._replace(density_model=DENSITY_SUMMATION)
        self._density_rows(f, self.lists, rows, n_act, prm, 0.0, self.term_data)
        return N[: self.nf]

    # -- checkpoints ------------------------------------------------------------------------------
    def state_arrays(self) -> dict:
        """The stepper's state a checkpoint stores besides the particles, bit for bit (names as the
        checkpoints have them since format 1: ``engine_*``, ``x_ref``, ``moving_*``)."""
        f, g, mv = self.fields, self.grid, self.motion
        st, si = clock_arrays(self.clock)
        return {"x_ref": f.xref, "engine_x2": f.x2, "engine_u2": f.u2, "engine_nbr": self.lists.nbr,
                "engine_cnt": self.lists.cnt, "engine_st": st, "engine_si": si,
                "moving_xref": mv.xref, "moving_acc": mv.acc, "engine_w_start": g.w_start,
                "engine_w_items": g.w_items, "engine_d_start": g.d_start, "engine_d_items": g.d_items}

    def restore_state(self, a: dict, stride: int) -> None:
        """Set the stepper's state from a checkpoint's arrays (``state_arrays``) and its list stride;
        raises ValueError naming what does not fit this case."""
        f, g, mv = self.fields, self.grid, self.motion
        if a["engine_nbr"].shape != (self.n_list * stride,) or a["engine_cnt"].shape != self.lists.cnt.shape or \
                a["engine_x2"].shape != f.x2.shape:
            raise ValueError("the engine arrays do not fit this case")
        if "moving_xref" in a and (a["moving_xref"].shape != mv.xref.shape or
                                   a["engine_w_items"].shape != g.w_items.shape):
            raise ValueError("the moving-wall arrays do not fit this case")
        set_clock(self.clock, np.asarray(a["engine_st"]), np.asarray(a["engine_si"]))
        f.x2[...] = a["engine_x2"]
        f.u2[...] = a["engine_u2"]
        f.xref[...] = a["x_ref"]
        self.lists = Lists(np.array(a["engine_nbr"], dtype=np.int32), self.lists.cnt, int(stride))
        self.lists.cnt[...] = a["engine_cnt"]
        if "moving_xref" in a:
            mv.xref[...] = a["moving_xref"]
            mv.acc[...] = a["moving_acc"]
            for name in ("w_start", "w_items", "d_start", "d_items"):
                getattr(g, name)[...] = a[f"engine_{name}"]
        self.lists_valid = True
