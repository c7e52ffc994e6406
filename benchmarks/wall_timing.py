"""The report's two timing tables (section III): `particles` against `one-layer` walls.

The hydrostatic tank and the dam break, at candidate-list (Verlet list) rebuild intervals 8, 12
and 16, a fixed number of steps each (7500 in the report), no output. For each run: the time of
the stepping loop (wall clock and CPU time of this process; compilation excluded; many steps per
compiled call, as `emps run`), the number of
particles (fluid + wall + dummy) and the neighbour-list builds. The two wall models run one after
the other for each interval, so that a change in the machine's load hits both alike; ``--repeat``
keeps the fastest of several runs.

    python benchmarks/wall_timing.py                       # 7500 steps, intervals 8 12 16
    python benchmarks/wall_timing.py --threads 1 --repeat 2 --json runs/wall_timing.json

Prints two markdown tables (one per case) for docs/results.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numba

from emps import Simulation, load_case

MODELS = ("particles", "one-layer")


def time_run(case: str, model: str, interval: int, steps: int) -> dict:
    sim = Simulation(load_case(case, {"wall.model": model, "neighbours.interval": interval,
                                      "output.vtu": False, "output.snapshots": False}))
    sim.compile()
    p = sim.particles
    w0, c0 = time.perf_counter(), time.process_time()
    sim.advance_engine(float("inf"), max_steps=steps)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"case": case, "model": model, "interval": interval, "steps": sim.steps, "wall_s": wall, "cpu_s": cpu,
            "particles": p.n_total, "fluid": p.n_fluid, "wall": p.n_wall,
            "dummy": p.n_dummy, "builds": sim.list_builds[0], "t_end_s": sim.t, "n_out": p.n_out}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=7500)
    ap.add_argument("--intervals", type=int, nargs="+", default=[8, 12, 16])
    ap.add_argument("--cases", nargs="+", default=["hydrostatic", "dambreak"])
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration; the fastest is kept")
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--json", help="also write every run to this JSON file")
    args = ap.parse_args(argv)
    if args.threads:
        numba.set_num_threads(args.threads)
    rows = []
    for case in args.cases:
        for interval in args.intervals:
            best = {}
            for _ in range(args.repeat):
                for model in MODELS:
                    r = time_run(case, model, interval, args.steps)
                    if model not in best or r["wall_s"] < best[model]["wall_s"]:
                        best[model] = r
            rows += [best[m] for m in MODELS]
    threads = numba.get_num_threads()
    for case in args.cases:
        sel = {(r["interval"], r["model"]): r for r in rows if r["case"] == case}
        a = sel[(args.intervals[0], "particles")]
        b = sel[(args.intervals[0], "one-layer")]
        print(f"\n{case}: {args.steps} steps, {threads} thread(s); particles: {a['particles']} "
              f"({a['fluid']} fluid + {a['wall']} wall + {a['dummy']} dummy) vs one-layer: {b['particles']} "
              f"({b['fluid']} fluid + {b['wall']} wall)\n")
        print("| list interval | particles wall (s) | one-layer wall (s) | ratio "
              "| particles CPU (s) | one-layer CPU (s) | ratio |")
        print("|---|---|---|---|---|---|---|")
        for iv in args.intervals:
            a, b = sel[(iv, "particles")], sel[(iv, "one-layer")]
            print(f"| {iv} | {a['wall_s']:.2f} | {b['wall_s']:.2f} | {b['wall_s'] / a['wall_s']:.2f} "
                  f"| {a['cpu_s']:.2f} | {b['cpu_s']:.2f} | {b['cpu_s'] / a['cpu_s']:.2f} |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"threads": threads, "runs": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
