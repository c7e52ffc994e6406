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

import inspect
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


def literal(fn, D: int, W: int, takes_w: bool):
    """``fn`` (a pass of ``passes.STAGES``) with D (and W) as constants (numba literals), as the
    driver calls it, callable from Python. Its argument list is the pass's own, read from its
    signature (numba inlines no call with ``*args``)."""
    names = list(inspect.signature(fn.py_func).parameters)[2 if takes_w else 1:]
    consts = "D, W" if takes_w else "D"
    src = f"def call({', '.join(names)}):\n    return fn({consts}, {', '.join(names)})\n"
    scope = {"fn": fn, "D": D, "W": W}
    exec(src, scope)  # noqa: S102 (a wrapper made from the pass's own parameter names)
    return njit(scope["call"])


def literal_passes(D: int, W: int) -> SimpleNamespace:
    """Every pass of ``passes.STAGES`` with D and W as constants, by name (the warm-up here,
    ``benchmarks/profile_step.py``)."""
    return SimpleNamespace(**{name: literal(fn, D, W, takes_w) for name, fn, takes_w in passes.STAGES})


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
    f, lists, wd, dt = e.fields, e.lists, e.term_data, 0.0
    #: each pass's arguments after D (and W), in the order of ``passes.STAGES``
    args = {
        "predict": (f, lists, none, e.prm, dt, wd),
        "density": (f, lists, none, e.prm, dt, wd),
        "density_rows": (f, lists, e.work.alist, none, e.prm, dt, wd),
        "density_rows_serial": (f, lists, e.work.alist, none, e.prm, dt, wd),
        "collide": (f, lists, none, e.prm, dt),
        "commit_density": (f, none, dt),
        "walls": (f, lists, empty, e.motion.acc),
        "smooth": (f, lists, none, e.prm),
        "pmin": (f, lists, none, empty),
        "correct": (f, lists, none, e.prm, dt, wd),
        "shift": (f, lists, none, e.prm),
    }
    for name, _, _ in passes.STAGES:
        getattr(k, name)(*args[name])
        if name == "walls":
            place_moving(e.d, f.x2, f.u2, e.motion, 0.0, e.nf)
            copy_moving(f.x, f.u, f.x2, f.u2, e.motion)


def main() -> int:
    """``python -m emps.stepper.warmup`` with the resolved case as JSON on stdin."""
    from emps.case.schema import load_case

    compile_passes(load_case(json.loads(sys.stdin.read())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
