"""How repeatable is a first-impact pressure peak? The Lobovsky P1 peak of every run of a sweep,
read at several time resolutions (running means), against the experiment read the same way.

    emps sweep lobovsky --param pressure.smoothing=0,0.5 --param fluid.sound_speed=19,20,21 \\
        --param pressure.zero_pressure_ratio=0.985,0.99 --set time.end=0.65 \\
        --set output.vtu=false --set output.snapshots=false --workers 2 --out sweeps/impact_peaks
    python benchmarks/impact_peaks.py sweeps/impact_peaks [--probe P1] [--group pressure.smoothing]

The sweep's small perturbations (sound speed +-5 %, n_fs/n0 0.985 or 0.99) stand for the
run-to-run scatter of a chaotic impact; the table gives, per width of the running mean and per
value of the grouping key, the median and the range of the simulated peak and of its error
against the experiment (one measured realisation). docs/validation.md, "Impact peaks".
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from emps.validation import metrics as M
from emps.validation.cases import IMPACT_THRESHOLD, IMPACT_WINDOW, LOB_PRESSURE, _lob_scales
from emps.validation.reference import load_reference
from emps.validation.rundata import RunData

WIDTHS_MS = (0, 2, 5, 10, 20)  # 0: the record as sampled


def peaks(t, p, widths_s, scale):
    """First-impact peak of one record (t in t sqrt(g/H)) for each running-mean width in s."""
    t0 = M.impact(t, p, IMPACT_THRESHOLD, IMPACT_WINDOW)["impact_time"]
    return [M.averaged_peak(t, p, t0, IMPACT_WINDOW, w * scale) for w in widths_s]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="a folder written by emps sweep lobovsky")
    ap.add_argument("--probe", default="P1", choices=sorted(LOB_PRESSURE))
    ap.add_argument("--group", default="pressure.smoothing", help="sweep column to group the runs by")
    args = ap.parse_args(argv)
    table = Path(args.sweep) / "sweep.csv"
    if not table.is_file():
        print(f"error: {table} not found (run emps sweep lobovsky first)", file=sys.stderr)
        return 2
    rows = [r for r in csv.DictReader(table.open(encoding="utf-8")) if r["status"] == "completed"]
    if not rows:
        print(f"error: no completed variant in {table}", file=sys.stderr)
        return 2
    widths = [w / 1000 for w in WIDTHS_MS]
    ref = load_reference(LOB_PRESSURE[args.probe])
    cols = list(ref)
    groups: dict[str, list] = {}
    exp = None
    for r in rows:
        rd = RunData.load(r["run_dir"])
        H, g, rho, s = _lob_scales(rd.case)
        if exp is None:
            exp = peaks(ref[cols[0]], ref[cols[1]], widths, s)
        sim = peaks(rd.probes["t"] * s, rd.probes[args.probe] / (rho * g * H), widths, s)
        groups.setdefault(r.get(args.group, ""), []).append(sim)
    print(f"{args.probe} first-impact peak, p/(rho g H), {len(rows)} runs of {args.sweep}")
    print(f"| running mean | experiment | {args.group} | runs | simulated: median (range) | error: median (range) |")
    print("|---|---|---|---|---|---|")
    for k, w in enumerate(WIDTHS_MS):
        for key, sims in groups.items():
            v = np.array([x[k] for x in sims])
            v = v[np.isfinite(v)]
            if not len(v) or not math.isfinite(exp[k]):
                continue
            e = 100 * (v / exp[k] - 1)
            label = "as sampled" if w == 0 else f"{w} ms"
            print(f"| {label} | {exp[k]:.2f} | {key} | {len(v)} | {np.median(v):.2f} ({v.min():.2f}-{v.max():.2f}) | "
                  f"{np.median(e):+.0f} % ({e.min():+.0f} to {e.max():+.0f} %) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
