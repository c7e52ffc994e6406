"""The GPU stepper: ``emps.stepper.engine.Engine``'s interface, the steps run by CUDA kernels.

``GpuEngine`` is an ``Engine`` (same host-side state, so that ``Simulation``, the run loop, the
outputs and the checkpoints work on it unchanged) whose ``advance``, ``rebuild`` and
``number_density`` run on the GPU. The particle data are uploaded once, at the first call, and
stay on the GPU, as the same named records as on the host (``emps.stepper.state``: ``Fields``,
``Lists``, ``Grid`` of device arrays, the clock ``GPU_CLOCK``): the host launches whole steps (the
kernels of ``emps.gpu.kernels``, in the order of ``emps.stepper.driver.advance``) and reads the
small clock once every few steps (``sync_every``) to learn whether the device stopped (``t_stop``,
unstable, particles out, a list row past the stride). The particles' arrays are copied back when
``advance`` returns, which ``Simulation`` asks for only at output and checkpoint times; the
engine's own buffers (second buffer, build positions, lists, out flags) are copied back only when
read (``state_arrays``, ``left_domain``).

A host write to the particles' arrays after the first call must be followed by ``upload()``
(nothing in emps does that: a checkpoint is restored before the first call).
"""

from __future__ import annotations

import math

import numpy as np
from numba import cuda

from emps.gpu import kernels as K
from emps.gpu.kernels import (
    GPU_CLOCK,
    HALT_LEFT,
    HALT_REBUILD,
    HALT_STOP,
    HALT_UNSTABLE,
    LONGEST,
    N_COUNTS,
    POINT_COLLIDE,
    POINT_END,
    POINT_PREDICT,
    POINT_START,
    TPB,
    blocks,
)
from emps.physics.collision import COLLISION_DYNAMIC
from emps.physics.density import DENSITY_CONTINUITY, DENSITY_SUMMATION
from emps.physics.operators import GRAD_SUM
from emps.physics.shifting import SHIFT_FICKIAN
from emps.stepper.control import LEFT_DOMAIN, STOP, UNSTABLE
from emps.stepper.engine import Engine
from emps.stepper.state import CLOCK, Fields, Lists
from emps.walls.hooks import TermData


class GpuEngine(Engine):
    """The stepper of one run on the GPU (``run.device = "cuda"``); see the module's doc."""

    device = "cuda"
    #: particle-steps per ``advance`` call that ``Simulation.advance_engine`` asks for (Ctrl-C is
    #: looked at between calls): a few seconds of GPU time
    call_particle_steps = 2_000_000_000

    def __init__(self, particles, params, wall, cells_per_radius: int = 2, sync_every: int = 16):
        self._dev = None
        self._stale = False  #: the host's copies of the engine's own buffers are older than the device's
        super().__init__(particles, params, wall, cells_per_radius)
        self.sync_every = int(sync_every)
        self.k = K.build(self.d, wall.code)
        prm = self.prm
        self._dynamic = prm.collision_model == COLLISION_DYNAMIC
        self._smooth = prm.pressure_smoothing > 0.0
        self._pmin = prm.gradient_model != GRAD_SUM
        self._continuity = prm.density_model == DENSITY_CONTINUITY
        self._shifting = prm.shifting_model == SHIFT_FICKIAN
        self._nb = blocks(self.nf)

    def cache_is_cold(self) -> bool:
        return False  # (the CPU's background compile of the passes is not needed)

    # -- data -------------------------------------------------------------------------------------
    def _ensure_device(self) -> None:
        if self._dev is None:
            self.upload()

    def upload(self) -> None:
        """Copy every array of the run to the GPU (the first call does it)."""
        to = cuda.to_device
        f, g, nf, d = self.fields, self.grid, self.nf, self.d
        n_cells = self.cell_grid.n_cells
        m = max(nf, 1)

        def scratch(shape, dtype=np.float64):
            return cuda.device_array(shape, dtype)

        df = Fields(*(to(a) for a in f))
        dg = g._replace(lo=to(np.ascontiguousarray(g.lo[:d])), dims=to(np.ascontiguousarray(g.dims[:d])),
                        f_start=scratch(n_cells + 2, np.int64), w_start=to(g.w_start), w_items=to(g.w_items),
                        d_start=to(g.d_start), d_items=to(g.d_items), order=scratch(m, np.int64),
                        cells=scratch(m, np.int64), tmp_f=scratch(1), tmp_i=scratch(m, np.int64),
                        tmp_b=scratch(1, np.int8))
        # the permutation's scratch: the fields it moves (the others are placeholders)
        sf = Fields(x=scratch((d, m)), u=scratch((d, m)), x2=scratch((d, m)), u2=scratch((d, m)), xref=scratch((d, 1)),
                    kind=scratch(m, np.int8), n=scratch(m), p=scratch(m), pmin=scratch(1), ps=scratch(1),
                    du=scratch((d + 1, m)), moved=scratch(m, np.int8), outflag=scratch(1, np.int8),
                    ids=scratch(m, np.int64))
        self._dev = {
            "f": df, "scratch": sf, "grid": dg,
            "lists": Lists(to(self.lists.nbr), to(self.lists.cnt), self.lists.stride),
            "terms": TermData(to(self.term_data.f), to(self.term_data.i), self.term_data.p),
            "acc": to(self.motion.acc), "clock": to(np.zeros(1, GPU_CLOCK)), "counts": to(np.zeros(N_COUNTS, np.int64)),
            "count": scratch(n_cells + 1, np.int64), "fill": scratch(n_cells + 1, np.int64),
            "part": to(np.zeros((3, self._nb))),
        }
        self._stale = False

    def download(self) -> None:
        """The particles' arrays and the clock back to the host (the engine's own buffers when read)."""
        df, f = self._dev["f"], self.fields
        for name in ("x", "u", "kind", "n", "p", "ids"):
            getattr(df, name).copy_to_host(getattr(f, name))
        self._read_clock()
        self._stale = True

    def _sync_buffers(self) -> None:
        """The engine's own buffers back to the host (a checkpoint, the particles out)."""
        if self._dev is None or not self._stale:
            return
        df, f, dl = self._dev["f"], self.fields, self._dev["lists"]
        for name in ("x2", "u2", "xref", "outflag"):
            getattr(df, name).copy_to_host(getattr(f, name))
        self.lists = Lists(dl.nbr.copy_to_host(), dl.cnt.copy_to_host(), dl.stride)
        self._stale = False

    def _read_clock(self) -> np.ndarray:
        c = self._dev["clock"].copy_to_host()
        for name in CLOCK.names:
            self.clock[name] = c[name]
        return c

    def _put_clock(self, t_stop: float = math.inf, dt: float = 0.0, **control) -> None:
        c = np.zeros(1, GPU_CLOCK)
        for name in CLOCK.names:
            c[name] = self.clock[name]
        c["t_stop"] = t_stop
        c["dt_given"] = dt
        for k, v in control.items():
            c[k] = v
        self._dev["clock"].copy_to_device(c)
        self._dev["counts"].copy_to_device(np.zeros(N_COUNTS, np.int64))

    def state_arrays(self) -> dict:
        self._sync_buffers()
        return super().state_arrays()

    def restore_state(self, a: dict, stride: int) -> None:
        super().restore_state(a, stride)
        self._dev = None  # (uploaded again at the next call, with the restored state)

    def left_domain(self) -> np.ndarray:
        self._sync_buffers()
        return super().left_domain()

    # -- kernels ----------------------------------------------------------------------------------
    def _rebuild_seq(self, point: int) -> None:
        """The list rebuild of one point of the step (gated on the device by the clock's ``reb``)."""
        k, d, g = self.k, self._dev, self.cell_grid
        at_x2 = point in (POINT_PREDICT, POINT_COLLIDE)
        f, grid, clock, counts = d["f"], d["grid"], d["clock"], d["counts"]
        Xs = f.x2 if at_x2 else f.x
        nf = self.nf
        bf = blocks(nf)
        k.sort_clear[blocks(g.n_cells + 1), TPB](d["count"], d["fill"], clock)
        k.sort_count[bf, TPB](Xs, f.kind, grid, d["count"], nf, g.n_cells, clock)
        k.sort_scan[1, TPB](d["count"], grid.f_start, clock)
        k.sort_scatter[bf, TPB](grid, d["fill"], nf, clock)
        k.sort_rank[bf, TPB](grid, nf, clock)
        k.permute_gather[bf, TPB](grid.order, f, d["scratch"], nf, clock)
        k.permute_back[bf, TPB](at_x2, f, d["scratch"], nf, clock)
        k.build_lists[blocks(self.n_list), TPB](Xs, grid, d["lists"], g.n_cells, self.prm, clock, counts)
        k.ctl_rebuild[1, 1](grid.f_start, g.n_cells, d["lists"].stride, point, clock, counts)

    def _stages(self, start: int):
        """The kernels of one step from stage ``start`` (0: the whole step; after a rebuild point,
        the stage that follows it), in the order of ``driver.advance``."""
        k, d, prm = self.k, self._dev, self.prm
        f, lists, terms, clock, counts, part, nb = d["f"], d["lists"], d["terms"], d["clock"], d["counts"], d["part"], \
            self._nb
        bf = blocks(self.nf)
        if start <= 0:
            k.ctl_begin[1, 1](prm, clock, counts)
            self._rebuild_seq(POINT_START)
            k.predict[bf, TPB](f, lists, prm, clock, terms, part)
            k.ctl_disp[1, TPB](part, nb, prm, clock)
            self._rebuild_seq(POINT_PREDICT)
        if start <= 1:
            k.density[bf, TPB](f, lists, prm, clock, terms, counts)
            if self._dynamic:
                k.pressure_max[bf, TPB](f, clock, part)
                k.ctl_pmax[1, TPB](part, nb, clock, counts)
                k.collide[bf, TPB](f, lists, prm, clock, counts)
            k.apply_collisions[bf, TPB](f, clock, counts, part)
            k.ctl_collide[1, TPB](part, nb, prm, clock, counts)
            self._rebuild_seq(POINT_COLLIDE)
        if start <= 2:
            k.density_rows[bf, TPB](f, lists, prm, clock, terms)
            k.walls[blocks(self.n_list - self.nf), TPB](f, lists, prm, d["acc"], clock)
            if self._smooth:
                k.smooth[bf, TPB](f, lists, prm, clock)
                k.copy_smoothed[bf, TPB](f, clock)
            if self._pmin:
                k.pmin[blocks(self.n_list), TPB](f, lists, prm, clock)
            k.correct[bf, TPB](f, lists, prm, clock, terms, counts, part)
            if self._continuity:
                k.commit_density[bf, TPB](f, clock)
            k.ctl_correct[1, TPB](part, nb, clock)
            if self._shifting:
                k.shift_sums_k[bf, TPB](f, lists, prm, clock, counts)
                k.shift_apply[bf, TPB](f, prm, clock, counts, part)
            k.ctl_end[1, TPB](part, nb, self._shifting, prm, clock, counts)
            k.mark_out[bf, TPB](f, clock)
            self._rebuild_seq(POINT_END)

    def _grow(self) -> None:
        """A row outgrew the stride: a larger one (``Engine.rebuild``'s rule), new empty lists."""
        longest = int(self._dev["counts"].copy_to_host()[LONGEST])
        stride = max(int(1.2 * longest) + 8, self._dev["lists"].stride + 8)
        self._new_lists(stride)
        self._dev["lists"] = Lists(cuda.to_device(self.lists.nbr), self._dev["lists"].cnt, stride)

    def _regrow(self, c) -> int:
        """After ``HALT_REBUILD``: grow the stride and rebuild at the point that halted until the
        rows fit; returns that point (the step then resumes after it)."""
        point = int(c["point"][0])
        while True:
            self._grow()
            c["halt"] = 0
            c["point"] = 0
            self._dev["clock"].copy_to_device(c)
            self._dev["counts"].copy_to_device(np.zeros(N_COUNTS, np.int64))
            self._rebuild_seq(point)
            c = self._dev["clock"].copy_to_host()
            if c["halt"][0] != HALT_REBUILD:
                return point

    # -- running ----------------------------------------------------------------------------------
    def rebuild(self, early: bool = False) -> None:
        """Re-sort the fluid by cell and rebuild the lists at the current positions, on the GPU."""
        self._ensure_device()
        self._put_clock(reb=1, reb_early=int(early))
        point = POINT_PREDICT if self._at_x2() else POINT_START
        self._rebuild_seq(point)
        c = self._read_clock()
        if c["halt"][0] == HALT_REBUILD:
            self._regrow(c)
        self.download()
        self.lists_valid = True

    def advance(self, t_stop: float = math.inf, max_steps: int = 2**62, dt: float = 0.0, max_phases: int = 0) -> int:
        """Run steps on the GPU until ``t_stop``, ``max_steps`` steps or a stop; returns the reason
        (``control.REASONS``), the state copied back (``Engine.advance``)."""
        if max_phases:
            raise NotImplementedError("max_phases: CPU engine only")
        self._ensure_device()
        if not self.lists_valid:
            self.rebuild()
        self._put_clock(float(t_stop), float(dt))
        s0 = self.steps
        done = 0
        t, last_dt = self.t, self.dt
        reason = STOP
        while done < max_steps:
            n = min(self.sync_every, max_steps - done)
            if last_dt > 0 and math.isfinite(t_stop):  # no more launches than steps to t_stop (+1: it stops)
                n = max(1, min(n, int((t_stop - t) / last_dt) + 2))
            for _ in range(n):
                self._stages(0)
            c = self._dev["clock"].copy_to_host()
            while c["halt"][0] == HALT_REBUILD:  # a row outgrew the stride: grow it, finish the step
                point = self._regrow(c)
                self._resume({POINT_START: 0.5, POINT_PREDICT: 1, POINT_COLLIDE: 2, POINT_END: 3}[point])
                c = self._dev["clock"].copy_to_host()
            done = int(c["steps"][0]) - s0
            t, last_dt = float(c["t"][0]), float(c["dt"][0])
            halt = int(c["halt"][0])
            if halt:
                reason = {HALT_STOP: STOP, HALT_UNSTABLE: UNSTABLE, HALT_LEFT: LEFT_DOMAIN}[halt]
                break
        self.download()
        return reason

    def _resume(self, stage) -> None:
        """The rest of a step that halted at a rebuild point: after the start's rebuild (0.5),
        after the predictor's (1), after the collisions' (2); after the end's (3) the step is done."""
        if stage == 0.5:
            k, d, prm = self.k, self._dev, self.prm
            k.predict[blocks(self.nf), TPB](d["f"], d["lists"], prm, d["clock"], d["terms"], d["part"])
            k.ctl_disp[1, TPB](d["part"], self._nb, prm, d["clock"])
            self._rebuild_seq(POINT_PREDICT)
            stage = 1
        if stage < 3:
            self._stages(stage)

    def number_density(self) -> np.ndarray:
        """The summation number density of the fluid at the current positions (``Engine``), on the GPU."""
        self._ensure_device()
        if not self.lists_valid:
            self.rebuild()
        d = self._dev
        n_act = self.n_act
        f = d["f"]
        if not self._at_x2():  # (the pass reads the second buffer)
            f = f._replace(x=f.x2, u=f.u2, x2=f.x, u2=f.u)
        N = cuda.to_device(np.zeros(self.n))
        f = f._replace(n=N, p=cuda.to_device(self.p.pressure.copy()), du=cuda.to_device(np.zeros_like(self.fields.du)),
                       moved=cuda.to_device(np.zeros_like(self.fields.moved)))
        prm = self.prm._replace(density_model=DENSITY_SUMMATION)
        self.k.density_all[blocks(n_act), TPB](f, d["lists"], prm, n_act, d["terms"])
        return N.copy_to_host()[: self.nf]
