"""Soak: the dam break for 200 000 steps with its memory (RSS) sampled; does it stay flat?

    python benchmarks/soak.py                        # 200 000 steps (about 15 min on 2 busy cores)
    python benchmarks/soak.py --steps 20000          # a shorter check
    python benchmarks/soak.py --analyse runs/soak/soak.json   # the verdict again, from saved samples

Runs ``dambreak`` with ``time.end`` far away and ``time.max_steps = STEPS`` (about 23 s of
simulated sloshing), every output on (probes, VTU, PNG pictures, a checkpoint every 10 000 steps),
in this process, sampling the resident set size (``VmRSS`` of /proc/self/status) every 1000 steps
from the time loop itself. (A sampling thread changes what it measures: in a trial its own malloc
arena grew the RSS by about 1 MB per 1000 steps, with no growth without it.)

Reports RSS at the start of the time loop, in the middle and at the end, the largest, and the
growth over the second half of the run with its least-squares slope. The first outputs (matplotlib
and its font caches, the allocator's pools at the sizes of the VTU and checkpoint buffers) raise the
RSS in a few steps over the first tens of thousands of steps; a leak would go on growing with the
steps. Memory is called flat when the second half grows by less than ``--tolerance-mb`` (5 MB):
by design the run keeps only its probe rows and VTU times growing (about 0.2 MB over 200 000 steps).
Writes ``OUT/soak.json``; exit 1 if not flat or the run did not complete.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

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
    ap.add_argument("--tolerance-mb", type=float, default=5.0)
    ap.add_argument("--analyse", metavar="SOAK_JSON", help="only analyse the samples of an earlier soak")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="more case overrides, as for emps run")
    args = ap.parse_args(argv)
    if args.analyse:
        return analyse(json.loads(Path(args.analyse).read_text()), args.tolerance_mb, None)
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
    report = {
        "command": "python benchmarks/soak.py --steps " + str(args.steps)
                   + "".join(f" --set {o}" for o in args.overrides),
        "case": args.case, "status": res.status, "message": res.summary["message"], "steps": res.summary["steps"],
        "t_end_s": res.summary["t_end"], "n_out": res.summary["n_out"], "rss_before_run_mb": before,
        "samples": samples,
    }
    Path(args.out).mkdir(parents=True, exist_ok=True)
    return analyse(report, args.tolerance_mb, Path(args.out) / "soak.json")


def analyse(report: dict, tolerance_mb: float, path: Path | None) -> int:
    samples = report["samples"]
    n = report["steps"]
    start, mid, end = at_step(samples, 1), at_step(samples, n // 2), samples[-1]
    half = [s for s in samples if s["step"] >= n // 2]
    x = np.array([s["step"] for s in half], dtype=float)
    y = np.array([s["rss_mb"] for s in half])
    slope = float(np.polyfit(x, y, 1)[0]) * 1e5 if len(half) > 2 else float("nan")  # MB per 100 000 steps
    growth = end["rss_mb"] - mid["rss_mb"]
    flat = abs(growth) < tolerance_mb
    report.update({
        "wall_s": end["wall_s"], "rss_start_mb": start["rss_mb"], "rss_start_step": start["step"],
        "rss_middle_mb": mid["rss_mb"], "rss_middle_step": mid["step"],
        "rss_end_mb": end["rss_mb"], "rss_end_step": end["step"],
        "rss_max_mb": max(s["rss_mb"] for s in samples),
        "growth_second_half_mb": growth, "slope_second_half_mb_per_100k_steps": slope,
        "tolerance_mb": tolerance_mb, "flat": flat,
    })
    if path is not None:
        path.write_text(json.dumps(report, indent=1) + "\n")
    print(f"{report['case']}: {report['status']} after {n} steps (t = {report['t_end_s']:.4g} s, "
          f"{end['wall_s']:.0f} s wall, {report['n_out']} particles out); {report['command']}")
    for label, s in (("start", start), ("middle", mid), ("end", end)):
        print(f"  RSS {label:6s} step {s['step']:7d}: {s['rss_mb']:7.1f} MB")
    print(f"  RSS max {report['rss_max_mb']:.1f} MB; second half {growth:+.1f} MB (slope {slope:+.2f} MB per "
          f"100 000 steps) -> {'flat' if flat else 'NOT flat'} (tolerance {tolerance_mb} MB)")
    print("  RSS every 10 000 steps (MB): " + " ".join(f"{s['rss_mb']:.0f}" for s in samples if s["step"] % 10000 == 0))
    return 0 if flat and report["status"] == "completed" else 1


if __name__ == "__main__":
    raise SystemExit(main())
