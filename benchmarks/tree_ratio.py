"""Two source trees side by side: the same case run alternately with each, the loop speed as a ratio.

    python benchmarks/tree_ratio.py OLD_SRC NEW_SRC [--case dambreak] [--set KEY=VALUE ...]
                                    [--threads 1 2] [--repeat 5] [--out FILE.json]

``OLD_SRC`` / ``NEW_SRC`` are the ``src`` folders of two checkouts (``git worktree add ../old REV``
gives one). Each run is ``python -m emps.cli run`` in its own process with ``PYTHONPATH`` set to the
tree, outputs off, one warm-up run per tree and thread count first (numba's cache), then the trees
alternately ``--repeat`` times, so that the drift of a shared machine falls on both alike. It reads
``particle_steps_per_s`` (the time loop only) from each run's summary and prints, per thread count,
the median of each tree and the ratio new/old of the medians, with the range of the pairwise ratios.
On a busy machine compare ratios, not absolute figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

OFF = ["output.vtu=false", "output.snapshots=false", "output.animation=false", "checkpoint.every_seconds=0"]


def run_once(src: str, case: str, sets: list[str], threads: int, out: Path) -> float:
    """Particle-steps per second of one run of ``case`` with the tree ``src``."""
    env = {**os.environ, "PYTHONPATH": src, "NUMBA_NUM_THREADS": str(threads)}
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "emps.cli", "run", case, "--out", str(out), "--overwrite", "--quiet"]
    for s in OFF + sets:
        cmd += ["--set", s]
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return float(json.loads((out / "summary.json").read_text())["particle_steps_per_s"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--case", default="dambreak")
    ap.add_argument("--set", action="append", default=[], dest="sets", metavar="KEY=VALUE")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for th in a.threads:
            speeds = {"old": [], "new": []}
            for tree in ("old", "new"):  # warm-up: numba's cache, the files
                run_once(getattr(a, tree), a.case, a.sets, th, Path(tmp) / tree)
            for _ in range(a.repeat):
                for tree in ("old", "new"):
                    speeds[tree].append(run_once(getattr(a, tree), a.case, a.sets, th, Path(tmp) / tree))
            ratios = [n / o for o, n in zip(speeds["old"], speeds["new"])]
            med = {k: statistics.median(v) for k, v in speeds.items()}
            results[th] = {"old": speeds["old"], "new": speeds["new"], "ratio_of_medians": med["new"] / med["old"],
                           "pair_ratios": ratios}
            print(f"{a.case} {' '.join(a.sets)} threads={th}: old {med['old'] / 1e6:.3f} M, new {med['new'] / 1e6:.3f} M "
                  f"particle-steps/s; new/old {med['new'] / med['old']:.3f} (pairs {min(ratios):.3f}-{max(ratios):.3f})",
                  flush=True)
    if a.out:
        a.out.write_text(json.dumps({"case": a.case, "set": a.sets, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
