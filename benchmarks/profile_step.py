"""Where the time of one step goes: each pass of the engine (and of the reference step) timed alone.

    python benchmarks/profile_step.py [--l0 0.012] [--threads 2] [--radius 3.5] [--reference] [--wall one-layer]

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
    ap.add_argument("--reference", action="store_true", help="also profile the reference step (stepper)")
    ap.add_argument("--wall", default="particles", help="wall model (particles, one-layer)")
    ap.add_argument("--steps", type=int, default=200, help="steps run before the passes are timed")
    ap.add_argument("--without-wall-terms", action="store_true",
                    help="time the passes with the wall model's engine terms switched off (one-layer: what the "
                         "passes would cost if the wall functions were free; the whole step is not timed then)")
    ap.add_argument("--cpu", action="store_true",
                    help="time the calling thread's CPU time instead of wall time (with --threads 1: robust on a busy machine)")
    a = ap.parse_args(argv)
    global CLOCK
    if a.cpu:
        CLOCK = time.thread_time
    numba.set_num_threads(a.threads)
    from emps import Simulation, load_case
    from emps.stepper import engine as E

    r = a.radius
    case = load_case("dambreak", {"resolution.l0": a.l0, "kernel.radius_density": r, "kernel.radius_gradient": r,
                                  "kernel.radius_laplacian": r, "wall.model": a.wall})
    sim = Simulation(case)
    sim.compile()
    sim.advance_engine(np.inf, max_steps=a.steps)
    eng = sim.engine
    p = sim.particles
    n_act = int(eng.si[E.J_NACT])
    st = eng.stride
    reps = max(5, int(3e6 / p.n_total))
    dt = 1e-12  # the state barely moves while timed
    fp, ip, wf, wi = eng.fp, eng.ip, eng.wf, eng.wi
    X, U = p.xt, p.ut
    rows = np.arange(n_act, dtype=np.int64)
    timings = {
        "predict (Laplacian, u*, x*)": lambda: E.pass_predict(X, U, eng.X2, eng.U2, eng.Xref, eng.nbr, eng.cnt, st, n_act, fp, ip, dt, wf, wi),
        "density (n, P, collision check)": lambda: E.pass_density(eng.X2, eng.U2, p.number_density, p.pressure, eng.DU, eng.moved, eng.nbr, eng.cnt, st, n_act, fp, ip, wf, wi),
        "walls (wall pressure)": lambda: E.pass_walls(eng.X2, p.pressure, eng.pmin, eng.nbr, eng.cnt, st, n_act, fp, ip),
        "correct (gradient, u, x, checks)": lambda: E.pass_correct(eng.X2, eng.U2, eng.X2.copy(), eng.U2.copy(), eng.Xref, eng.outflag, p.ids, p.pressure, eng.pmin, eng.nbr, eng.cnt, st, n_act, fp, ip, dt, wf, wi),
        "density of all rows (reference for a full recompute)": lambda: E.pass_density_rows(eng.X2, eng.U2, p.number_density.copy(), p.pressure.copy(), eng.DU, eng.moved, eng.nbr, eng.cnt, st, rows, n_act, fp, ip, wf, wi),
    }
    if a.without_wall_terms:
        ip[E.I_WALL] = 0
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
    if a.reference:
        from emps.stepper.reference import correct, predict

        ref = Simulation(case, engine=False)
        q, nl = ref.particles, ref.neighbours
        nl.build(q.x, q.kind)

        def ref_step():
            predict(q.x, q.u, q.kind, nl.nbr_off, nl.nbr, ref.re_l, ref.lap_coef, ref.lap_model, case.fluid.viscosity,
                    ref.g, dt, q.n_fluid, ref._lap)
            correct(q.x, q.u, q.kind, nl.nbr_off, nl.nbr, dt, q.n_fluid, q.n_list, case.fluid.density,
                    case.collision.distance * ref.l0, case.collision.restitution, ref.re_n, ref.re_g, ref.grad_coef,
                    ref.grad_model, ref.pressure_model.code, ref._p_prm, ref.g, 0.5 * ref.l0, ref._nstar, q.pressure,
                    ref._pmin, ref._grad, ref._ubuf, ref._speed)

        from emps.physics import operators as O
        from emps.stepper import reference as S
        from emps.physics.pressure import pressure_kernel

        nfq, x, u, k, off, nb = q.n_fluid, q.x, q.u, q.kind, nl.nbr_off, nl.nbr
        ub, sp = ref._ubuf, ref._speed
        parts = {
            "laplacian": lambda: O.laplacian(x, k, u, off, nb, ref.re_l, ref.lap_coef, ref.lap_model, nfq, ref._lap),
            "predictor update": lambda: S._advance_predictor(x, u, k, ref._lap * 0, 0.0, ref.g * 0, 0.0, nfq),
            "collision": lambda: O.collision(x, u, k, off, nb, case.collision.distance * ref.l0, 0.2, nfq, ub),
            "collision update": lambda: S._apply_collision(x, u, u[:nfq].copy(), k, 0.0, nfq),
            "number_density": lambda: O.number_density(x, k, off, nb, ref.re_n, nfq, ref._nstar),
            "pressure": lambda: pressure_kernel(ref._nstar, k, q.pressure, nfq, ref.pressure_model.code, ref._p_prm),
            "wall_pressure": lambda: O.wall_pressure(x, k, q.pressure, off, nb, ref.re_g, case.fluid.density, ref.g,
                                                     0.5 * ref.l0, nfq, q.n_list),
            "pressure_gradient": lambda: O.pressure_gradient(x, k, q.pressure, ref._pmin, off, nb, ref.re_g,
                                                             ref.grad_coef, ref.grad_model, nfq, ref._grad),
            "corrector update": lambda: S._advance_corrector(x, u, k, ref._grad * 0, 1000.0, 0.0, nfq, sp),
        }
        pairs_ref = int(off[nfq])
        print(f"reference step (stepper), {len(nb) / q.n_list:.1f} list entries per row:")
        for name, f in parts.items():
            v = best(f, reps)
            print(f"  {name:50s} {v * 1e6:10.1f} {v / nfq * 1e9:9.1f} {v / pairs_ref * 1e9:9.2f}")
        v = best(ref_step, reps)
        print(f"{'reference step (stepper.predict + correct)':52s} {v * 1e6:10.1f} {v / q.n_fluid * 1e9:9.1f}")
        v = best(lambda: nl.build(q.x, q.kind), max(3, reps // 10))
        print(f"{'reference list build (neighbours.build_verlet)':52s} {v * 1e6:10.1f} {v / q.n_fluid * 1e9:9.1f}")


if __name__ == "__main__":
    main()
