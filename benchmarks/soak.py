"""Soak: the dam break for 200 000 steps with its memory (RSS) sampled; does it stay flat?

    python benchmarks/soak.py                    # 200 000 steps, the built-in outputs and checkpoints
    python benchmarks/soak.py --steps 20000      # a shorter check

Runs ``dambreak`` with ``time.end`` far away and ``time.max_steps = STEPS`` (about 22 s of
simulated sloshing), every output on (probes, VTU, PNG pictures, a checkpoint every 10 000 steps),
in this process, sampling the resident set size (``VmRSS`` of /proc/self/status) every 1000
steps, from the time loop itself (a sampling thread would change what it measures: its own malloc
arena grew the RSS by about 1 MB per 1000 steps in a trial, with no growth without it). Reports RSS at the start of the time loop, in the
middle and at the end, the largest, and the growth from 10 % of the steps to the end (after the
first outputs have warmed up their caches). Memory is called flat when that growth is under
``--tolerance-mb`` (20 MB): what the run must keep in memory grows by design only by its probe rows
and the list of VTU times (about 0.1 MB here). Writes ``OUT/soak.json``; exit 1 if not flat or the
run did not complete.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import emps


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def at_step(samples, step):
    """The first sample at or after ``step``."""
    for s in samples:
        if s["step"] >= step:
            return s
    return samples[-1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--case", default="dambreak")
    ap.add_argument("--out", default="runs/soak")
    ap.add_argument("--every", type=int, default=1000, help="steps between RSS samples (default 1000)")
    ap.add_argument("--tolerance-mb", type=float, default=20.0)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="more case overrides, as for emps run")
    args = ap.parse_args(argv)
    sets = ["time.end=1e6", f"time.max_steps={args.steps}", "checkpoint.every_steps=10000", *args.overrides]
    sim = emps.Simulation(emps.load_case(args.case, sets))
    samples: list[dict] = []
    t0 = time.monotonic()
    check = sim.check

    def check_and_sample():  # called by the loop after every step, in the main thread
        check()
        if sim.steps % args.every == 0 or sim.steps == 1:
            samples.append({"wall_s": time.monotonic() - t0, "step": sim.steps, "t": sim.t, "rss_mb": rss_mb()})

    sim.check = check_and_sample
    before = rss_mb()
    res = sim.run(args.out, progress=False)
    samples.append({"wall_s": time.monotonic() - t0, "step": sim.steps, "t": sim.t, "rss_mb": rss_mb()})
    n = res.summary["steps"]
    start = at_step(samples, 1)
    warm = at_step(samples, n // 10)
    mid = at_step(samples, n // 2)
    end = samples[-1]
    growth = end["rss_mb"] - warm["rss_mb"]
    flat = growth < args.tolerance_mb
    report = {
        "command": "python benchmarks/soak.py --steps " + str(args.steps) + "".join(f" --set {o}" for o in args.overrides), "case": args.case, "status": res.status,
        "message": res.summary["message"], "steps": n, "t_end_s": res.summary["t_end"],
        "wall_s": end["wall_s"], "n_out": res.summary["n_out"], "rss_before_run_mb": before,
        "rss_start_mb": start["rss_mb"], "rss_start_step": start["step"],
        "rss_10pc_mb": warm["rss_mb"], "rss_10pc_step": warm["step"],
        "rss_middle_mb": mid["rss_mb"], "rss_middle_step": mid["step"],
        "rss_end_mb": end["rss_mb"], "rss_end_step": end["step"],
        "rss_max_mb": max(s["rss_mb"] for s in samples), "growth_10pc_to_end_mb": growth,
        "tolerance_mb": args.tolerance_mb, "flat": flat, "samples": samples,
    }
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "soak.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"{args.case}: {res.status} after {n} steps (t = {res.summary['t_end']:.4g} s, {end['wall_s']:.0f} s wall, "
          f"{res.summary['n_out']} particles out)")
    for label, s in (("start", start), ("10 %", warm), ("middle", mid), ("end", end)):
        print(f"  RSS {label:6s} step {s['step']:7d}: {s['rss_mb']:7.1f} MB")
    print(f"  RSS max {report['rss_max_mb']:.1f} MB; growth from 10 % to the end {growth:+.1f} MB "
          f"-> {'flat' if flat else 'NOT flat'} (tolerance {args.tolerance_mb} MB)")
    return 0 if flat and res.status == "completed" else 1


if __name__ == "__main__":
    raise SystemExit(main())
