"""The CUDA kernels of one E-MPS step: the passes of ``emps.stepper.passes`` one thread per particle.

Each kernel is a thin loop body around the *same* per-particle functions as the CPU passes
(``passes._predict_one``, ``_density_one``, ``_wall_one``, ``_collide_one``, ``_correct_one``,
``_shift_one``, ``_shifted_one``; ``driver.move_collided``; ``physics.pairs.smoothed_pressure``;
``physics.operators.minimum_row``; ``neighbours.celllists.cell_of`` and ``_build_row``) and the
*same* step control (``emps.stepper.control``: ``begin_step``, ``after_predict``,
``after_collisions``, ``end_step``, ``too_far``, ``rebuild_due``), turned into device functions
from their Python source by ``emps.gpu.shared.device``. They take the step's state by name, as the
CPU passes do (``emps.stepper.state``: ``Fields``, ``Lists``, ``Grid`` of device arrays; the wall
model's ``TermData``). Gather-style, as on the CPU: thread i writes only particle i's entries. The
reductions of a step (largest move, largest speed, largest pressure) are exact maxima, reduced per
block in shared memory into ``part`` and then by a one-block *control kernel*; the counts
(colliding particles, non-finite speeds, particles out, the longest list row) are integer atomics
into ``counts`` (``HITS``, ``BAD``, ``OUT``, ``LONGEST``; their order does not matter). No
floating-point atomics: the results do not depend on the thread schedule.

Control on the device, so that the host launches whole steps without waiting for them: the clock is
the CPU's (``CLOCK``) with the control fields of ``GPU_CLOCK`` after it (the stop time, a forced
dt, the step's maxima, a rebuild request, ``halt``). The control kernels take the driver's
decisions with the shared control functions and write them there; every kernel returns at once
while ``halt`` is set, so that the host may launch more steps than are done and read the outcome
once in a while (``emps.gpu.engine``).

Kernels are made per dimension ``D`` (``build``; a closure constant, so only that branch of the
row functions is compiled) and per wall model (only the multi-layer particle wall, code 0, whose
terms are all zero: its hooks are bound to its own term functions).
"""

from __future__ import annotations

from functools import cache
from types import SimpleNamespace

import numpy as np
from numba import cuda, float64

from emps.gpu.shared import device, simulated
from emps.neighbours.celllists import _build_row, cell_of
from emps.particles import OUT
from emps.physics.carried import smoothed_pressure
from emps.physics.operators import minimum_row
from emps.stepper import passes
from emps.stepper.control import (
    LEFT_DOMAIN,
    REBUILD,
    STOP,
    UNSTABLE,
    after_collisions,
    after_predict,
    begin_step,
    end_step,
    rebuild_due,
    too_far,
)
from emps.stepper.driver import move_collided
from emps.stepper.state import CLOCK
from emps.walls import WALL_TERMS

#: threads per block (a power of two: the block reductions halve it); few in the simulator, which
#: runs every thread of a block as a Python thread
TPB = 16 if simulated() else 128

#: the GPU's clock: the CPU's, then the control fields
GPU_CLOCK = np.dtype(CLOCK.descr + [
    ("t_stop", np.float64),  # s, run to this time
    ("dt_given", np.float64),  # s, a forced time step (0: the rule)
    ("pmax", np.float64),  # Pa, the step's largest fluid pressure (dynamic collision)
    ("dmax", np.float64),  # m^2, the corrector's largest squared move since the build
    ("vmax", np.float64),  # m/s, the corrector's largest speed
    ("halt", np.int64),  # 0 while running, else 1 + the reason (``control.REASONS``)
    ("point", np.int64),  # the rebuild point that halted (a row past the stride)
    ("reb", np.int64),  # 1: rebuild the lists at the next rebuild point
    ("reb_early", np.int64),  # 1: that rebuild is an early one
    ("stop_next", np.int64),  # 1: the step landed on t_stop; halt at the next start
    ("mark_out", np.int64),  # 1: the particles out of the domain become OUT
])
#: the integer atomics (``counts``)
HITS, BAD, OUT_COUNT, LONGEST = range(4)
N_COUNTS = 4
HALT_STOP, HALT_REBUILD, HALT_LEFT, HALT_UNSTABLE = STOP + 1, REBUILD + 1, LEFT_DOMAIN + 1, UNSTABLE + 1
#: rebuild points of a step (``point`` when a list row outgrew the stride): where the driver
#: may rebuild: at the step's start (x^k), after the predictor (x*), after the collisions (x**),
#: at the step's end (x^{k+1})
POINT_START, POINT_PREDICT, POINT_COLLIDE, POINT_END = range(4)


def blocks(n: int) -> int:
    return max(1, (int(n) + TPB - 1) // TPB)


# -- the wall model's hooks (emps.walls.hooks) as device functions ------------------------------------
#: the model's own term functions: bound per wall model in the device copies (``hooks``)
_t_density = _t_laplacian = _t_gradient = _t_collision = _t_constrain = None


def _wall_density(W, D, i, X, wf, wi, wp):
    return _t_density(D, i, X, wf, wi, wp)


def _wall_laplacian(W, D, i, X, U, wf, wi, wp):
    return _t_laplacian(D, i, X, U, wf, wi, wp)


def _wall_gradient(W, D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    return _t_gradient(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp)


def _wall_collision(W, D, i, X, U, dist, restitution, wf, wi, wp):
    return _t_collision(D, i, X, U, dist, restitution, wf, wi, wp)


def _wall_constrain(W, D, i, X, U, slot, record, wf, wi, wp):
    _t_constrain(D, i, X, U, slot, record, wf, wi, wp)


def hooks(W: int) -> dict:
    """``{hook name: device function}`` for wall code ``W``: ``emps.walls.hooks``'s dispatch, bound
    to the model's own terms (``WALL_TERMS[W]``) from their source."""
    t = WALL_TERMS[W]
    own = {"_t_density": device(t.density), "_t_laplacian": device(t.laplacian), "_t_gradient": device(t.gradient),
           "_t_collision": device(t.collision), "_t_constrain": device(t.constrain)}
    return {"wall_density": device(_wall_density, own), "wall_laplacian": device(_wall_laplacian, own),
            "wall_gradient": device(_wall_gradient, own), "wall_collision": device(_wall_collision, own),
            "wall_constrain": device(_wall_constrain, own)}


# -- block reductions ----------------------------------------------------------------------------------
@cuda.jit(device=True)
def block_max(sh, v):
    """The largest ``v`` of the block (every thread must call it; ``sh``: shared ``[TPB]``)."""
    t = cuda.threadIdx.x
    sh[t] = v
    cuda.syncthreads()
    s = TPB // 2
    while s > 0:
        if t < s:
            a = sh[t]
            b = sh[t + s]
            sh[t] = a if a > b else b
        cuda.syncthreads()
        s //= 2
    r = sh[0]
    cuda.syncthreads()
    return r


@cuda.jit(device=True)
def partial_max(sh, part, k, nb):
    """The largest of ``part[k, :nb]`` (one block, every thread calls it)."""
    t = cuda.threadIdx.x
    v = 0.0
    for b in range(t, nb, TPB):
        x = part[k, b]
        v = x if x > v else v
    return block_max(sh, v)


@cache
def build(D: int, W: int = 0) -> SimpleNamespace:
    """The kernels of dimension ``D`` and wall code ``W`` (compiled on first launch)."""
    hk = hooks(W)
    predict_one = device(passes._predict_one, hk)
    density_one = device(passes._density_one, hk)
    correct_one = device(passes._correct_one, hk)
    wall_one = device(passes._wall_one)
    smoothed = device(smoothed_pressure)
    minimum = device(minimum_row)
    collide_one = device(passes._collide_one)
    shift_one = device(passes._shift_one)
    shifted_one = device(passes._shifted_one)
    collided_move = device(move_collided)
    cell = device(cell_of)
    build_row = device(_build_row)
    begin = device(begin_step)
    predicted = device(after_predict)
    collided = device(after_collisions)
    end = device(end_step)
    far = device(too_far)
    due = device(rebuild_due)
    before = set(locals()) | {"before"}

    # -- control ------------------------------------------------------------------------------------
    @cuda.jit
    def ctl_begin(prm, clock, counts):
        """Start of a step: stop after a step that landed on t_stop; the scheduled rebuild; dt."""
        c = clock[0]
        if cuda.grid(1) != 0 or c["halt"] != 0:
            return
        if c["stop_next"] != 0:
            c["halt"] = HALT_STOP
            return
        counts[HITS] = 0
        counts[BAD] = 0
        counts[OUT_COUNT] = 0
        if due(prm, c):
            c["reb"] = 1
            c["reb_early"] = 0
        begin(prm, c, c["t_stop"], c["dt_given"])
        c["phase"] = 0

    @cuda.jit
    def ctl_disp(part, nb, prm, clock):
        """After the predictor: an early rebuild at x* if a particle moved more than skin/2."""
        sh = cuda.shared.array(TPB, float64)
        m = partial_max(sh, part, 0, nb)
        c = clock[0]
        if cuda.threadIdx.x == 0 and c["halt"] == 0:
            if predicted(prm, c, m):
                c["reb"] = 1
                c["reb_early"] = 1

    @cuda.jit
    def ctl_pmax(part, nb, clock, counts):
        """Dynamic collision: the largest fluid pressure of the step; the collision pass recounts."""
        sh = cuda.shared.array(TPB, float64)
        m = partial_max(sh, part, 0, nb)
        c = clock[0]
        if cuda.threadIdx.x == 0 and c["halt"] == 0:
            c["pmax"] = m
            counts[HITS] = 0

    @cuda.jit
    def ctl_collide(part, nb, prm, clock, counts):
        """After the collisions moved particles: how many; a full rebuild at x** if far."""
        sh = cuda.shared.array(TPB, float64)
        m = partial_max(sh, part, 0, nb)
        c = clock[0]
        if cuda.threadIdx.x == 0 and c["halt"] == 0:
            if collided(prm, c, counts[HITS], m):
                c["reb"] = 1
                c["reb_early"] = 1

    @cuda.jit
    def ctl_correct(part, nb, clock):
        """After the corrector: the largest speed and move."""
        sh = cuda.shared.array(TPB, float64)
        v = partial_max(sh, part, 0, nb)
        d = partial_max(sh, part, 1, nb)
        c = clock[0]
        if cuda.threadIdx.x == 0 and c["halt"] == 0:
            c["vmax"] = v
            c["dmax"] = d

    @cuda.jit
    def ctl_end(part, nb, shifting, prm, clock, counts):
        """End of a step (``control.end_step``): the clock, unstable, particles out, the early
        rebuild at x^{k+1}, the stop at t_stop."""
        sh = cuda.shared.array(TPB, float64)
        s = partial_max(sh, part, 2, nb)
        c = clock[0]
        if cuda.threadIdx.x != 0 or c["halt"] != 0:
            return
        dmax = c["dmax"]
        out = counts[OUT_COUNT]
        if shifting and out == 0:
            dmax = dmax if dmax > s else s
        e = end(prm, c, c["t_stop"], c["vmax"], counts[BAD], dmax, out)
        if e == UNSTABLE:
            c["halt"] = HALT_UNSTABLE
            return
        if e == LEFT_DOMAIN:
            c["mark_out"] = 1
            c["halt"] = HALT_LEFT
            return
        if far(prm, dmax):
            c["reb"] = 1
            c["reb_early"] = 1
        if c["clamped"]:
            c["stop_next"] = 1

    @cuda.jit
    def mark_out(f, clock):
        """Particles outside the domain become OUT (``driver.advance``)."""
        kind, N, P, outflag = f.kind, f.n, f.p, f.outflag
        i = cuda.grid(1)
        c = clock[0]
        if c["mark_out"] == 0 or i >= c["n_act"]:
            return
        if outflag[i]:
            kind[i] = OUT
            N[i] = 0.0
            P[i] = 0.0

    # -- 1. predict ---------------------------------------------------------------------------------
    @cuda.jit
    def predict(f, lists, prm, clock, terms, part):
        sh = cuda.shared.array(TPB, float64)
        i = cuda.grid(1)
        c = clock[0]
        v = 0.0
        if c["halt"] == 0 and i < c["n_act"]:
            v = predict_one(D, W, i, f.x, f.u, f.x2, f.u2, f.xref, lists.nbr, lists.cnt, lists.stride, prm, c["dt"],
                            terms.f, terms.i, terms.p)
        m = block_max(sh, v)
        if cuda.threadIdx.x == 0:
            part[0, cuda.blockIdx.x] = m

    # -- 2. density, pressure, collisions -------------------------------------------------------------
    @cuda.jit
    def density(f, lists, prm, clock, terms, counts):
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or i >= c["n_act"]:
            return
        if density_one(D, W, i, f.x2, f.u2, f.n, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, prm, c["dt"],
                       terms.f, terms.i, terms.p, True):
            cuda.atomic.add(counts, HITS, 1)

    @cuda.jit
    def pressure_max(f, clock, part):
        P = f.p
        sh = cuda.shared.array(TPB, float64)
        i = cuda.grid(1)
        c = clock[0]
        v = 0.0
        if c["halt"] == 0 and i < c["n_act"]:
            v = P[i] if P[i] > 0.0 else 0.0
        m = block_max(sh, v)
        if cuda.threadIdx.x == 0:
            part[0, cuda.blockIdx.x] = m

    @cuda.jit
    def collide(f, lists, prm, clock, counts):
        """``passes.collide``: the dynamic collision after the density pass."""
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or i >= c["n_act"]:
            return
        if collide_one(D, i, f.x2, f.u2, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, prm, c["dt"],
                       c["pmax"]):
            cuda.atomic.add(counts, HITS, 1)

    @cuda.jit
    def apply_collisions(f, clock, counts, part):
        """``driver._apply_collisions``: x** = x* + dt du, u** = u* + du of the colliding particles."""
        X2, U2, Xref, DU, moved = f.x2, f.u2, f.xref, f.du, f.moved
        sh = cuda.shared.array(TPB, float64)
        i = cuda.grid(1)
        c = clock[0]
        v = 0.0
        if c["halt"] == 0 and counts[HITS] > 0 and i < c["n_act"] and moved[i]:
            v = collided_move(D, i, X2, U2, Xref, DU, c["dt"])
        m = block_max(sh, v)
        if cuda.threadIdx.x == 0:
            part[0, cuda.blockIdx.x] = m

    @cuda.jit
    def density_rows(f, lists, prm, clock, terms):
        """n and P (no collision) of the rows a collision changed: the moved particles and the
        fluid that lists one (the lists are symmetric: ``driver._affected_rows``), or all rows
        after a full rebuild."""
        moved = f.moved
        nbr, cnt, stride = lists.nbr, lists.cnt, lists.stride
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or c["n_moved"] == 0 or i >= c["n_act"]:
            return
        aff = c["full"] != 0 or moved[i] != 0
        if not aff:
            for q in range(i * stride, i * stride + cnt[0, i]):
                if moved[nbr[q]]:
                    aff = True
                    break
        if aff:
            density_one(D, W, i, f.x2, f.u2, f.n, f.p, f.du, moved, nbr, cnt, stride, prm, c["dt"], terms.f, terms.i,
                        terms.p, False)

    @cuda.jit
    def density_all(f, lists, prm, n_rows, terms):
        """n and P of the rows ``i < n_rows`` at ``f.x2`` (``Engine.number_density``), at dt = 0."""
        i = cuda.grid(1)
        if i < n_rows:
            density_one(D, W, i, f.x2, f.u2, f.n, f.p, f.du, f.moved, lists.nbr, lists.cnt, lists.stride, prm, 0.0,
                        terms.f, terms.i, terms.p, False)

    # -- 3. wall pressures, smoothing, neighbourhood minimum --------------------------------------------
    @cuda.jit
    def walls(f, lists, prm, acc, clock):
        r = cuda.grid(1)
        i = prm.n_fluid + r
        if clock[0]["halt"] != 0 or i >= prm.n_list:
            return
        wall_one(D, i, f.x2, f.p, lists.nbr, lists.cnt, lists.stride, prm, acc)

    @cuda.jit
    def smooth(f, lists, prm, clock):
        X, P, PS = f.x2, f.p, f.ps
        nbr, cnt, stride = lists.nbr, lists.cnt, lists.stride
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or i >= c["n_act"]:
            return
        re = prm.re_gradient
        a = i * stride
        PS[i] = smoothed(D, i, X, P, nbr, a, a + cnt[1, i], re, re * re, prm.density, prm.g0, prm.g1, prm.g2,
                         prm.floor, prm.pressure_smoothing)

    @cuda.jit
    def copy_smoothed(f, clock):
        P, PS = f.p, f.ps
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or i >= c["n_act"]:
            return
        P[i] = PS[i]

    @cuda.jit
    def pmin(f, lists, prm, clock):
        X, P, Pmin = f.x2, f.p, f.pmin
        nbr, cnt, stride = lists.nbr, lists.cnt, lists.stride
        r = cuda.grid(1)
        c = clock[0]
        n_act = c["n_act"]
        nf, n_list = prm.n_fluid, prm.n_list
        if c["halt"] != 0 or r >= n_act + n_list - nf:
            return
        i = r if r < n_act else nf + r - n_act
        re = prm.re_gradient
        Pmin[i] = minimum(D, i, X, P, nbr, i * stride, i * stride + cnt[1, i], re * re)

    # -- 4. correct -----------------------------------------------------------------------------------
    @cuda.jit
    def correct(f, lists, prm, clock, terms, counts, part):
        sh = cuda.shared.array(TPB, float64)
        i = cuda.grid(1)
        c = clock[0]
        v = 0.0
        d = 0.0
        if c["halt"] == 0 and i < c["n_act"]:
            v, d, o = correct_one(D, W, i, f.x2, f.u2, f.x, f.u, f.xref, f.outflag, f.ids, f.p, f.pmin, lists.nbr,
                                  lists.cnt, lists.stride, prm, c["dt"], terms.f, terms.i, terms.p)
            if v != v:
                cuda.atomic.add(counts, BAD, 1)
            if o:
                cuda.atomic.add(counts, OUT_COUNT, 1)
        mv = block_max(sh, v)
        md = block_max(sh, d)
        if cuda.threadIdx.x == 0:
            part[0, cuda.blockIdx.x] = mv
            part[1, cuda.blockIdx.x] = md

    @cuda.jit
    def commit_density(f, clock):
        N, DU = f.n, f.du
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or i >= c["n_act"]:
            return
        N[i] += c["dt"] * DU[D, i]

    @cuda.jit
    def shift_sums_k(f, lists, prm, clock, counts):
        """``passes.shift``, first half: every shift from the unshifted positions."""
        i = cuda.grid(1)
        c = clock[0]
        if c["halt"] != 0 or counts[OUT_COUNT] != 0 or i >= c["n_act"]:
            return
        shift_one(D, i, f.x, f.du, lists.nbr, lists.cnt, lists.stride, prm)

    @cuda.jit
    def shift_apply(f, prm, clock, counts, part):
        """``passes.shift``, second half: the shifts applied; the largest move since the build."""
        sh = cuda.shared.array(TPB, float64)
        i = cuda.grid(1)
        c = clock[0]
        disp = 0.0
        if c["halt"] == 0 and counts[OUT_COUNT] == 0 and i < c["n_act"]:
            disp = shifted_one(D, i, f.x, f.xref, f.n, f.du, prm)
        m = block_max(sh, disp)
        if cuda.threadIdx.x == 0:
            part[2, cuda.blockIdx.x] = m

    # -- the neighbour lists (emps.neighbours.celllists, driver.resort) ----------------------------------
    @cuda.jit
    def sort_clear(count, fill, clock):
        c = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or c >= count.shape[0]:
            return
        count[c] = 0
        fill[c] = 0

    @cuda.jit
    def sort_count(Xs, kind, grid, count, nf, n_cells, clock):
        """The cell of each fluid particle (OUT: the extra last bucket) and each cell's count."""
        cells = grid.cells
        i = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or i >= nf:
            return
        c = n_cells if kind[i] == OUT else cell(Xs, i, grid.lo, grid.inv_h, grid.dims)
        cells[i] = c
        cuda.atomic.add(count, c, 1)

    @cuda.jit
    def sort_scan(count, start, clock):
        """``start`` = the exclusive prefix sum of ``count`` (one block: each thread a chunk)."""
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0:
            return
        sh = cuda.shared.array(TPB, np.int64)
        t = cuda.threadIdx.x
        n = count.shape[0]
        chunk = (n + TPB - 1) // TPB
        a = min(t * chunk, n)
        b = min(a + chunk, n)
        s = 0
        for c in range(a, b):
            s += count[c]
        sh[t] = s
        cuda.syncthreads()
        if t == 0:  # (TPB partial sums: serial is exact and short)
            run = 0
            for q in range(TPB):
                v = sh[q]
                sh[q] = run
                run += v
        cuda.syncthreads()
        run = sh[t]
        for c in range(a, b):
            start[c] = run
            run += count[c]
        if t == TPB - 1:
            start[n] = run

    @cuda.jit
    def sort_scatter(grid, fill, nf, clock):
        """Each particle into its bucket, in any order (the rank pass orders each bucket)."""
        cells, start, tmp = grid.cells, grid.f_start, grid.tmp_i
        i = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or i >= nf:
            return
        c = cells[i]
        tmp[start[c] + cuda.atomic.add(fill, c, 1)] = i

    @cuda.jit
    def sort_rank(grid, nf, clock):
        """The stable order (``celllists.sort_fluid``): within its bucket a particle's slot is the
        number of bucket members of lower index, so the order is a function of the positions and
        the previous order only, as on the CPU."""
        cells, start, tmp, order = grid.cells, grid.f_start, grid.tmp_i, grid.order
        i = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or i >= nf:
            return
        c = cells[i]
        a = start[c]
        b = start[c + 1]
        r = 0
        for q in range(a, b):
            if tmp[q] < i:
                r += 1
        order[a + r] = i

    @cuda.jit
    def permute_gather(order, f, sf, nf, clock):
        """The fluid's arrays in the new order into the scratch fields ``sf``."""
        X, U, X2, U2, DU, P, N, ids, kind, moved = f.x, f.u, f.x2, f.u2, f.du, f.p, f.n, f.ids, f.kind, f.moved
        sX, sU, sX2, sU2, sDU, sP, sN = sf.x, sf.u, sf.x2, sf.u2, sf.du, sf.p, sf.n
        sids, skind, smoved = sf.ids, sf.kind, sf.moved
        s = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or s >= nf:
            return
        o = order[s]
        for q in range(D):
            sX[q, s] = X[q, o]
            sU[q, s] = U[q, o]
            sX2[q, s] = X2[q, o]
            sU2[q, s] = U2[q, o]
        for q in range(D + 1):
            sDU[q, s] = DU[q, o]
        sP[s] = P[o]
        sN[s] = N[o]
        sids[s] = ids[o]
        skind[s] = kind[o]
        smoved[s] = moved[o]

    @cuda.jit
    def permute_back(at_x2, f, sf, nf, clock):
        """The permuted arrays back in place; x_ref = the stage's positions."""
        X, U, X2, U2, DU, P, N, ids, kind, moved = f.x, f.u, f.x2, f.u2, f.du, f.p, f.n, f.ids, f.kind, f.moved
        Xref = f.xref
        sX, sU, sX2, sU2, sDU, sP, sN = sf.x, sf.u, sf.x2, sf.u2, sf.du, sf.p, sf.n
        sids, skind, smoved = sf.ids, sf.kind, sf.moved
        s = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0 or s >= nf:
            return
        for q in range(D):
            X[q, s] = sX[q, s]
            U[q, s] = sU[q, s]
            X2[q, s] = sX2[q, s]
            U2[q, s] = sU2[q, s]
            Xref[q, s] = sX2[q, s] if at_x2 else sX[q, s]
        for q in range(D + 1):
            DU[q, s] = sDU[q, s]
        P[s] = sP[s]
        N[s] = sN[s]
        ids[s] = sids[s]
        kind[s] = skind[s]
        moved[s] = smoved[s]

    @cuda.jit
    def build_lists(Xs, grid, lists, n_cells, prm, clock, counts):
        """``celllists.build_lists``: the rows of the active fluid and the walls; OUT rows empty."""
        cnt = lists.cnt
        f_start = grid.f_start
        r = cuda.grid(1)
        k = clock[0]
        if k["halt"] != 0 or k["reb"] == 0:
            return
        nf, n_list = prm.n_fluid, prm.n_list
        n_act = f_start[n_cells]
        if r < nf - n_act:  # the OUT rows
            i = n_act + r
            cnt[0, i] = 0
            cnt[1, i] = 0
            cnt[2, i] = 0
        if r >= n_act + n_list - nf:
            return
        i = r if r < n_act else nf + r - n_act
        m = build_row(D, i, nf, Xs, grid.lo, grid.inv_h, grid.dims, grid.reach, grid.r_list * grid.r_list, f_start,
                      grid.w_start, grid.w_items, grid.d_start, grid.d_items, lists.stride, lists.nbr, cnt,
                      prm.wall_wall != 0)
        cuda.atomic.max(counts, LONGEST, m)

    @cuda.jit
    def ctl_rebuild(f_start, n_cells, stride, point, clock, counts):
        """After a rebuild: the counters (``driver.resort``). A row past the stride halts with the
        request kept (``reb``, ``reb_early``): the host grows the stride and runs the rebuild again
        (the fluid is sorted already, so the sort keeps its order), then resumes the step."""
        c = clock[0]
        if cuda.grid(1) != 0 or c["halt"] != 0 or c["reb"] == 0:
            return
        c["n_act"] = f_start[n_cells]
        if counts[LONGEST] > stride:  # (the host reads the longest row, grows the stride, resets it)
            c["halt"] = HALT_REBUILD
            c["point"] = point
            return
        counts[LONGEST] = 0
        c["since"] = 0
        c["builds"] += 1
        if c["reb_early"]:
            c["early"] += 1
        c["reb"] = 0
        c["reb_early"] = 0

    kernels = {k: v for k, v in locals().items() if k not in before}
    return SimpleNamespace(**kernels)
