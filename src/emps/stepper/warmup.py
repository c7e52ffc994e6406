"""The first compile of a case on two cores: its passes compiled in a second process.

numba compiles one function at a time. When the disk cache holds nothing for a case's kind
(dimension, wall model), ``passes_in_background`` starts ``python -m emps.stepper.warmup``, which
compiles the step's passes (``emps.stepper.passes``) for that kind into numba's cache while the
first process compiles the list build and the probes; the driver then finds the passes in the
cache. The second process works on a coarse copy of the case (the compiled code depends on the
types of the arrays, not on their sizes) and runs no step (every pass is called on no particle).
Anything that goes wrong there only costs the time it saved: the first process compiles what is
missing itself.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
from numba import njit

from emps.stepper import passes


def passes_in_background(case) -> subprocess.Popen | None:
    """Start compiling the passes of ``case`` in a second process (None on a single CPU)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    if cpus < 2:
        return None
    from emps.case.schema import resolved

    data = resolved(case)
    tank = min(data["geometry"]["tank"])
    data["resolution"]["l0"] = max(data["resolution"]["l0"], tank / 8.0)  # a few hundred particles
    data["geometry"].pop("walls", None)  # (a small mesh wall may hold no node of the coarse lattice)
    proc = subprocess.Popen([sys.executable, "-m", "emps.stepper.warmup"], stdin=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True)
    try:
        proc.stdin.write(json.dumps(data))
        proc.stdin.close()
    except OSError:
        pass
    return proc


def literal_passes(D: int, W: int) -> SimpleNamespace:
    """Each pass with D and W as constants (numba literals), as the driver calls it, callable from
    Python (the warm-up here, ``benchmarks/profile_step.py``)."""

    @njit
    def predict(X, U, X2, U2, Xref, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
        return passes.predict(D, W, X, U, X2, U2, Xref, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp)

    @njit
    def density(X, U, N, P, DU, moved, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
        return passes.density(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp)

    @njit
    def density_rows(X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp):
        passes.density_rows(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp)

    @njit
    def density_rows_serial(X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp):
        passes.density_rows_serial(D, W, X, U, N, P, DU, moved, nbr, cnt, stride, rows, n_rows, prm, dt, wf, wi, wp)

    @njit
    def collide(X, U, P, DU, moved, nbr, cnt, stride, n_act, prm, dt):
        return passes.collide(D, X, U, P, DU, moved, nbr, cnt, stride, n_act, prm, dt)

    @njit
    def commit_density(N, DU, n_act, dt):
        passes.commit_density(D, N, DU, n_act, dt)

    @njit
    def shift(X, Xref, N, DU, nbr, cnt, stride, n_act, prm):
        return passes.shift(D, X, Xref, N, DU, nbr, cnt, stride, n_act, prm)

    @njit
    def walls(X, P, nbr, cnt, stride, prm, acc):
        passes.walls(D, X, P, nbr, cnt, stride, prm, acc)

    @njit
    def smooth(X, P, PS, nbr, cnt, stride, n_act, prm):
        passes.smooth(D, X, P, PS, nbr, cnt, stride, n_act, prm)

    @njit
    def pmin(X, P, Pmin, nbr, cnt, stride, n_act, prm):
        passes.pmin(D, X, P, Pmin, nbr, cnt, stride, n_act, prm)

    @njit
    def correct(X2, U2, X, U, Xref, outflag, ids, P, Pmin, nbr, cnt, stride, n_act, prm, dt, wf, wi, wp):
        return passes.correct(D, W, X2, U2, X, U, Xref, outflag, ids, P, Pmin, nbr, cnt, stride, n_act, prm, dt,
                              wf, wi, wp)

    return SimpleNamespace(predict=predict, density=density, density_rows=density_rows,
                           density_rows_serial=density_rows_serial, collide=collide, commit_density=commit_density, shift=shift,
                           walls=walls, smooth=smooth, pmin=pmin, correct=correct)


def compile_passes(case) -> None:
    """Compile (into numba's cache) every pass of the case's kind, on no particle."""
    from emps.case.params import RunParameters
    from emps.geometry.fluid import fluid_particles
    from emps.particles import Particles
    from emps.stepper.engine import Engine
    from emps.walls import WALL_MODELS
    from emps.walls.motion import copy_moving, place_moving

    wall = WALL_MODELS[case.wall.model](case)
    p = Particles.from_blocks(fluid_particles(case), *wall.build())
    params = RunParameters.from_case(case, wall.total_layers)
    e = Engine(p, params, wall)
    k = literal_passes(e.d, wall.code)
    none = np.int64(0)  # the passes run over no particle: only their compilation is wanted
    empty = e.prm._replace(n_fluid=0, n_list=0)  # (the wall pass loops over n_fluid..n_list)
    dt = 0.0
    k.predict(p.xt, p.ut, e.X2, e.U2, e.Xref, e.nbr, e.cnt, e.stride, none, e.prm, dt, e.wf, e.wi, e.wp)
    k.density(e.X2, e.U2, p.number_density, p.pressure, e.DU, e.moved, e.nbr, e.cnt, e.stride, none, e.prm, dt,
              e.wf, e.wi, e.wp)
    for rows in (k.density_rows, k.density_rows_serial):
        rows(e.X2, e.U2, p.number_density, p.pressure, e.DU, e.moved, e.nbr, e.cnt, e.stride, e.alist, none,
             e.prm, dt, e.wf, e.wi, e.wp)
    k.collide(e.X2, e.U2, p.pressure, e.DU, e.moved, e.nbr, e.cnt, e.stride, none, e.prm, dt)
    k.commit_density(p.number_density, e.DU, none, dt)
    k.shift(p.xt, e.Xref, p.number_density, e.DU, e.nbr, e.cnt, e.stride, none, e.prm)
    k.walls(e.X2, p.pressure, e.nbr, e.cnt, e.stride, empty, e.mv[6])
    place_moving(e.d, e.X2, e.U2, e.mv, 0.0, e.nf)
    copy_moving(p.xt, p.ut, e.X2, e.U2, e.mv)
    k.smooth(e.X2, p.pressure, e.ps, e.nbr, e.cnt, e.stride, none, e.prm)
    k.pmin(e.X2, p.pressure, e.pmin, e.nbr, e.cnt, e.stride, none, empty)
    k.correct(e.X2, e.U2, p.xt, p.ut, e.Xref, e.outflag, p.ids, p.pressure, e.pmin, e.nbr, e.cnt, e.stride, none,
              e.prm, dt, e.wf, e.wi, e.wp)


def main() -> int:
    """``python -m emps.stepper.warmup`` with the resolved case as JSON on stdin."""
    from emps.cache import configure
    from emps.case.schema import load_case

    configure()  # (inherited from the first process; by hand: emps/cache.py)
    compile_passes(load_case(json.loads(sys.stdin.read())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
