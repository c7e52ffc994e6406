"""Where the time of one step goes: each pass of the stepper timed alone.

    python benchmarks/profile_step.py [--l0 0.012] [--threads 2] [--radius 3.5] [--wall one-layer]

Runs the dam break for 200 steps (``--steps``; so the particles are mixed), then times every pass many times
on the same state and prints microseconds per call, per particle and per pair; best of 5.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np


CLOCK = time.perf_counter


def best(f, reps, rounds=5):
    f()
    t = []
    for _ in range(rounds):
        t0 = CLOCK()
        for _ in range(reps):
            f()
        t.append((CLOCK() - t0) / reps)
    return min(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--l0", type=float, default=0.012)
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    ap.add_argument("--radius", type=float, default=3.5, help="re / l0 of all three operators")
    ap.add_argument("--wall", default="particles", help="wall model (particles, one-layer)")
    ap.add_argument("--steps", type=int, default=200, help="steps run before the passes are timed")
    ap.add_argument("--without-wall-terms", action="store_true",
                    help="time the passes with the particle wall's (empty) terms in place of the wall model's "
                         "(one-layer: what the passes would cost if the wall functions were free; the whole step "
                         "is not timed then)")
    ap.add_argument("--cpu", action="store_true",
                    help="time the calling thread's CPU time instead of wall time (with --threads 1: robust on a busy machine)")
    a = ap.parse_args(argv)
    global CLOCK
    if a.cpu:
        CLOCK = time.thread_time
    numba.set_num_threads(a.threads)
    from emps import Simulation, load_case
    from emps.stepper.warmup import literal_passes

    r = a.radius
    case = load_case("dambreak", {"resolution.l0": a.l0, "kernel.radius_density": r, "kernel.radius_gradient": r,
                                  "kernel.radius_laplacian": r, "wall.model": a.wall})
    sim = Simulation(case)
    sim.compile()
    sim.advance_engine(np.inf, max_steps=a.steps)
    eng = sim.engine
    p = sim.particles
    n_act = eng.n_act
    st = eng.stride
    reps = max(5, int(3e6 / p.n_total))
    dt = 1e-12  # the state barely moves while timed
    prm, lists, terms = eng.prm, eng.lists, eng.term_data
    D, W = p.dim, 0 if a.without_wall_terms else sim.wall.code

    k = literal_passes(D, W)  # the passes with D and W as constants, as the driver calls them
    f = eng.fields
    f_copy = f._replace(x=f.x2.copy(), u=f.u2.copy())  # (correct writes x^{k+1} here, not into the state)
    f_rows = f._replace(n=f.n.copy(), p=f.p.copy())
    rows = np.arange(n_act, dtype=np.int64)
    timings = {
        "predict (Laplacian, u*, x*)": lambda: k.predict(f, lists, n_act, prm, dt, terms),
        "density (n, P, collision check)": lambda: k.density(f, lists, n_act, prm, dt, terms),
        "walls (wall pressure)": lambda: k.walls(f, lists, prm, eng.motion.acc),
        "correct (gradient, u, x, checks)": lambda: k.correct(f_copy, lists, n_act, prm, dt, terms),
        "density of all rows (reference for a full recompute)": lambda: k.density_rows(f_rows, lists, rows, n_act, prm,
                                                                                       dt, terms),
    }
    res = {k: best(f, reps) for k, f in timings.items()}
    res["list rebuild (sort + lists)"] = best(lambda: eng.rebuild(), max(3, reps // 10))
    step_reps = max(20, reps // 4)

    def steps():
        eng.advance(np.inf, max_steps=step_reps, dt=dt)

    if not a.without_wall_terms:
        res["whole step (driver, rebuilds included)"] = best(steps, 1) / step_reps
    pairs = int(eng.cnt[2, :n_act].sum())
    print(f"dam break ({a.wall} wall{', terms off' if a.without_wall_terms else ''}) at step {a.steps}, l0 = {a.l0} m, re = {r} l0, {a.threads} thread(s){' (CPU time)' if a.cpu else ''}: {p.n_fluid} fluid + {p.n_wall} wall + "
          f"{p.n_dummy} dummy particles; list {pairs / n_act:.1f} entries per fluid row, stride {st}")
    print(f"{'pass':52s} {'us/call':>10s} {'ns/fluid':>9s} {'ns/entry':>9s}")
    for k, v in res.items():
        print(f"{k:52s} {v * 1e6:10.1f} {v / n_act * 1e9:9.1f} {v / pairs * 1e9:9.2f}")


if __name__ == "__main__":
    main()
