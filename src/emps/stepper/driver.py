"""The compiled driver: whole E-MPS steps inside compiled code, many per call.

``advance`` runs the passes of ``emps.stepper.passes`` step after step, with the step's control of
``emps.stepper.control`` (the time-step rule, the step that reaches ``t_stop`` shortened to land on
it, how a step ends). It re-sorts the fluid by cell and rebuilds the lists itself (``resort``:
every ``neighbours.interval`` steps, or early when a particle has moved more than skin/2 since the
last build, checked at every stage's positions), and returns to Python only when a list row
outgrew the stride (``REBUILD``), fluid particles left the domain, the run went unstable, or at
``t_stop`` / after ``max_steps``. The step is a small state machine (the clock's ``phase``) so
that a rebuild in the middle of a step resumes where it stopped.

The state comes by name: ``s`` is a ``emps.stepper.state.StepState`` (fields, scratch, lists,
grid, clock, wall data, moving walls), ``req`` a ``Request``.
"""

from __future__ import annotations

from numba import literally, njit

from emps.neighbours.celllists import bin_into, build_lists, permute_columns, permute_vector, sort_fluid
from emps.particles import OUT
from emps.physics.collision import COLLISION_DYNAMIC
from emps.physics.density import DENSITY_CONTINUITY
from emps.physics.operators import GRAD_SUM
from emps.physics.shifting import SHIFT_FICKIAN
from emps.stepper import passes
from emps.stepper.control import (
    LEFT_DOMAIN,
    PAUSE,
    REASONS,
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
from emps.stepper.state import swapped
from emps.walls.motion import copy_moving, mark_moving_built, place_moving

__all__ = ["LEFT_DOMAIN", "PAUSE", "REASONS", "REBUILD", "STOP", "UNSTABLE", "advance", "resort"]

SERIAL_ROWS = 256  # recompute fewer affected rows than this without a parallel region


@njit(cache=True, error_model="numpy")
def _apply_collisions(f, n_act, dt, mlist):
    """Move the colliding particles at x* (``f.x2``: x** = x* + dt du, u** = u* + du); returns (how
    many, the largest squared move of those since the last build)."""
    X2, U2, Xref, DU, moved = f.x2, f.u2, f.xref, f.du, f.moved
    D = X2.shape[0]
    k = 0
    dmax = 0.0
    for i in range(n_act):
        if moved[i]:
            mlist[k] = i
            k += 1
            dmax = max(dmax, move_collided(D, i, X2, U2, Xref, DU, dt))
    return k, dmax


@njit(inline="always", cache=True, error_model="numpy")
def move_collided(D, i, X2, U2, Xref, DU, dt):
    """x** = x* + dt du, u** = u* + du of colliding particle i; returns its squared move since the
    last list build (m^2). (The CPU's serial loop and the GPU's kernel call it.)"""
    disp = 0.0
    for c in range(D):
        X2[c, i] += dt * DU[c, i]
        U2[c, i] += DU[c, i]
        dx = X2[c, i] - Xref[c, i]
        disp += dx * dx
    return disp


@njit(cache=True)
def _affected_rows(work, n_moved, lists):
    """Fluid rows whose number density changes when the particles ``work.mlist[:n_moved]`` move:
    the moved particles and the fluid in their lists (lists are symmetric); into ``work.alist``,
    returns how many."""
    mlist, aff, alist = work.mlist, work.aff, work.alist
    nbr, cnt, stride = lists.nbr, lists.cnt, lists.stride
    na = 0
    for t in range(n_moved):
        i = mlist[t]
        if not aff[i]:
            aff[i] = 1
            alist[na] = i
            na += 1
        for q in range(i * stride, i * stride + cnt[0, i]):
            j = nbr[q]
            if not aff[j]:
                aff[j] = 1
                alist[na] = j
                na += 1
    for t in range(na):
        aff[alist[t]] = 0
    return na


@njit(cache=True)
def resort(D, s, at_x2, early, prm):
    """Re-sort the fluid by cell (every per-particle array alike, the moved list renumbered) and
    rebuild the lists at the positions of the current stage (``f.x2`` if ``at_x2``, else ``f.x``;
    the other buffers are permuted too; moving walls are binned again where they are).
    Returns False if a row did not fit in the stride (the lists are then incomplete: grow them and
    call again)."""
    f = swapped(s.fields) if at_x2 else s.fields
    X, U, X2, U2, DU, Xref, kind, N, P, ids, moved = f.x, f.u, f.x2, f.u2, f.du, f.xref, f.kind, f.n, f.p, f.ids, \
        f.moved
    g = s.grid
    lo, dims, inv_h, order, f_start, cells = g.lo, g.dims, g.inv_h, g.order, g.f_start, g.cells
    tmp_f, tmp_i, tmp_b = g.tmp_f, g.tmp_i, g.tmp_b
    mlist = s.work.mlist
    c = s.clock[0]
    nf = prm.n_fluid
    n_act = sort_fluid(X, kind, nf, lo, inv_h, dims, order, f_start, cells)
    nm = c["n_moved"]
    if nm > 0:  # renumber the moved particles of the current step (tmp_i: old slot -> new slot)
        for q in range(nf):
            tmp_i[order[q]] = q
        for t in range(nm):
            mlist[t] = tmp_i[mlist[t]]
    permute_columns(X, order, nf, tmp_f)
    permute_columns(U, order, nf, tmp_f)
    permute_columns(X2, order, nf, tmp_f)
    permute_columns(U2, order, nf, tmp_f)
    permute_columns(DU, order, nf, tmp_f)
    permute_vector(P, order, nf, tmp_f)
    permute_vector(N, order, nf, tmp_f)
    permute_vector(ids, order, nf, tmp_i)
    permute_vector(kind, order, nf, tmp_b)
    permute_vector(moved, order, nf, tmp_b)
    mv = s.motion
    if mv.slot.shape[0] > 0:  # moving walls: bin the wall and dummy particles where they are now
        bin_into(X, nf, prm.n_list, lo, inv_h, dims, g.w_start, g.w_items)
        bin_into(X, prm.n_list, X.shape[1], lo, inv_h, dims, g.d_start, g.d_items)
        mark_moving_built(X, mv)
    longest = build_lists(D, X, n_act, nf, prm.n_list, g, s.lists, prm.wall_wall != 0)
    for k in range(X.shape[0]):
        for i in range(nf):
            Xref[k, i] = X[k, i]
    c["n_act"] = n_act
    c["since"] = 0
    c["builds"] += 1
    if early:
        c["early"] += 1
    return longest <= s.lists.stride


@njit(cache=True, error_model="numpy", nogil=True)
def advance(D, W, s, prm, req):
    """Run steps until ``req.t_stop`` (the step that reaches it is shortened to land on it), after
    ``req.max_steps`` steps, or until Python is needed; returns the reason (``REASONS``).

    ``D`` (dimension) and ``W`` (wall model code) are compile-time constants. Moving walls
    (``s.motion``) are put where they are at t + dt right after the predictor (x*, the positions the
    density, pressure and corrector read) and so into x^{k+1}; the predictor's viscous term reads
    them at t. ``req.dt_given > 0`` forces that step (``Simulation.step``); otherwise dt follows
    ``control.time_step``. ``req.max_phases > 0`` pauses after that many stages (tests). A list row
    that outgrows the stride returns ``REBUILD`` (Python grows the lists). Releases the GIL."""
    literally(D)
    literally(W)
    f, lists, terms, mv = s.fields, s.lists, s.terms, s.motion
    c = s.clock[0]
    t_stop = req.t_stop
    moving = mv.slot.shape[0] > 0
    done = 0
    phases = 0
    while True:
        if req.max_phases > 0 and phases >= req.max_phases:
            return PAUSE
        phases += 1
        ph = c["phase"]
        if ph == 0:
            if done >= req.max_steps:
                return STOP
            if rebuild_due(prm, c):
                if not resort(D, s, False, False, prm):
                    return REBUILD
            n_act = c["n_act"]
            dt = begin_step(prm, c, t_stop, req.dt_given)
            dmax = passes.predict(D, W, f, lists, n_act, prm, dt, terms)
            if moving:
                x2, u2 = f.x2, f.u2
                t_next = t_stop if c["clamped"] else c["t"] + dt
                dmax = max(dmax, place_moving(D, x2, u2, mv, t_next, prm.n_fluid))
            if after_predict(prm, c, dmax):
                if not resort(D, s, True, True, prm):
                    return REBUILD
        elif ph == 1:
            n_act = c["n_act"]
            dt = c["dt"]
            hits = passes.density(D, W, f, lists, n_act, prm, dt, terms)
            if prm.collision_model == COLLISION_DYNAMIC:
                hits = passes.collide(D, f, lists, n_act, prm, dt)
            nm, dmax = 0, 0.0
            if hits > 0:
                nm, dmax = _apply_collisions(f, n_act, dt, s.work.mlist)
            if after_collisions(prm, c, nm, dmax):
                if not resort(D, s, True, True, prm):
                    return REBUILD
        elif ph == 2:
            n_act = c["n_act"]
            dt = c["dt"]
            alist = s.work.alist
            if c["full"]:
                for t_ in range(n_act):
                    alist[t_] = t_
                na = n_act
                c["full"] = 0
            else:
                na = _affected_rows(s.work, c["n_moved"], lists)
            if na > SERIAL_ROWS:
                passes.density_rows(D, W, f, lists, alist, na, prm, dt, terms)
            else:  # a handful of rows: not worth waking the threads
                passes.density_rows_serial(D, W, f, lists, alist, na, prm, dt, terms)
            c["phase"] = 3
        else:
            n_act = c["n_act"]
            dt = c["dt"]
            passes.walls(D, f, lists, prm, mv.acc)
            if prm.pressure_smoothing > 0.0:
                passes.smooth(D, f, lists, n_act, prm)
            if prm.gradient_model != GRAD_SUM:
                passes.pmin(D, f, lists, n_act, prm)
            vmax, bad, dmax, out = passes.correct(D, W, f, lists, n_act, prm, dt, terms)
            if moving:
                copy_moving(f.x, f.u, f.x2, f.u2, mv)
            if prm.density_model == DENSITY_CONTINUITY:
                passes.commit_density(D, f, n_act, dt)
            if prm.shifting_model == SHIFT_FICKIAN and out == 0:
                dmax = max(dmax, passes.shift(D, f, lists, n_act, prm))
            done += 1
            end = end_step(prm, c, t_stop, vmax, bad, dmax, out)
            if end == UNSTABLE:
                return UNSTABLE
            if end == LEFT_DOMAIN:  # these particles become OUT (the lists must then be rebuilt)
                kind, N, P, outflag = f.kind, f.n, f.p, f.outflag
                for i in range(n_act):
                    if outflag[i]:
                        kind[i] = OUT
                        N[i] = 0.0
                        P[i] = 0.0
                return LEFT_DOMAIN
            if too_far(prm, dmax):
                if not resort(D, s, False, True, prm):
                    return REBUILD
            if c["clamped"]:
                return STOP
