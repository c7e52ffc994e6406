"""Kill a dam break with SIGKILL at a random moment, resume it, and compare with a run done in one go.

    python benchmarks/kill_resume.py                      # 0.5 s dam break, one kill
    python benchmarks/kill_resume.py --kills 3 --seed 7   # three kills at random moments

1. The reference: ``emps run dambreak --set time.end=END`` in one go (its wall time T is measured).
2. The same run with a checkpoint every ``--every-steps`` steps, killed with SIGKILL at a moment
   drawn uniformly between its first probe rows and 0.95 T after its start (a kill before the
   first checkpoint leaves no checkpoint: ``--resume`` then starts the known run again, from the
   resolved case the folder's ``summary.json`` holds from the start, status ``running``).
3. Every file the killed run left is read back: probes.csv (every row whole), the PVD and every
   VTU (parsed), every PNG (complete: signature and IEND chunk); no temporary file is left.
4. ``emps run --resume DIR``; then probes.csv must be byte-identical to the reference's, and the
   final particle state (positions, velocities, kinds, pressures, number densities), every VTU
   file and the PVD too. Exit status 0 when every kill passes; a JSON report in ``OUT/report.json``.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from emps.outputs.vtu import read_vtu_points
from emps.runtime import checkpoint


def emps_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "emps", *args]


def check_readable(out: Path) -> dict:
    lines = (out / "probes.csv").read_text().splitlines()
    n_cols = len(lines[0].split(","))
    rows = [ln for ln in lines[1:]]
    for ln in rows:
        vals = ln.split(",")
        assert len(vals) == n_cols, f"half a row in probes.csv: {ln!r}"
        [float(v) for v in vals]
    vtus = sorted((out / "vtu").glob("*.vtu")) if (out / "vtu").is_dir() else []
    for f in vtus:
        read_vtu_points(f)
    if (out / "particles.pvd").exists():
        ET.parse(out / "particles.pvd")
    pngs = sorted((out / "snapshots").glob("*.png")) if (out / "snapshots").is_dir() else []
    for f in pngs:
        b = f.read_bytes()
        assert b[:8] == b"\x89PNG\r\n\x1a\n" and b[-12:-4] == b"\x00\x00\x00\x00IEND", f"incomplete {f}"
    tmp = [str(f) for f in out.rglob(".*.tmp")]
    assert not tmp, f"temporary files left: {tmp}"
    return {"probe_rows": len(rows), "vtu_files": len(vtus), "png_files": len(pngs)}


def compare(ref: Path, run: Path) -> dict:
    same = {"probes.csv": (ref / "probes.csv").read_bytes() == (run / "probes.csv").read_bytes(),
            "particles.pvd": (ref / "particles.pvd").read_bytes() == (run / "particles.pvd").read_bytes()}
    va, vb = sorted((ref / "vtu").glob("*.vtu")), sorted((run / "vtu").glob("*.vtu"))
    same["vtu"] = [f.name for f in va] == [f.name for f in vb] and all(
        a.read_bytes() == b.read_bytes() for a, b in zip(va, vb))
    a, b = checkpoint.latest(ref), checkpoint.latest(run)
    for k in ("x", "u", "kind", "pressure", "number_density"):
        same[f"final {k}"] = bool(np.array_equal(a.arrays[k], b.arrays[k]))
    same["steps"] = a.steps == b.steps
    return same


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--end", type=float, default=0.5, help="simulated end time, s (default 0.5)")
    ap.add_argument("--kills", type=int, default=1, help="how many killed-and-resumed runs (default 1)")
    ap.add_argument("--every-steps", type=int, default=500, help="checkpoint interval in steps (default 500)")
    ap.add_argument("--seed", type=int, default=None, help="random seed for the kill moments")
    ap.add_argument("--out", default="runs/kill_resume", help="work folder (default runs/kill_resume)")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(args.out)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    sets = ["--set", f"time.end={args.end}"]
    t0 = time.monotonic()
    subprocess.run(emps_cmd("run", "dambreak", "--quiet", "--out", str(work / "reference"), *sets), check=True)
    t_ref = time.monotonic() - t0
    ref_summary = json.loads((work / "reference" / "summary.json").read_text())
    print(f"reference: {ref_summary['steps']} steps to t = {ref_summary['t_end']:.4g} s in {t_ref:.1f} s wall")
    report = {"end_s": args.end, "reference_steps": ref_summary["steps"], "reference_wall_s": t_ref, "kills": []}
    ok = True
    for k in range(args.kills):
        out = work / f"killed_{k}"
        start = time.monotonic()
        proc = subprocess.Popen(emps_cmd("run", "dambreak", "--quiet", "--out", str(out), *sets,
                                         "--set", f"checkpoint.every_steps={args.every_steps}"))
        probes = out / "probes.csv"
        while not (probes.exists() and len(probes.read_text().splitlines()) > 2) and proc.poll() is None:
            time.sleep(0.01)
        first = time.monotonic() - start
        time.sleep(rng.uniform(0.0, max(0.0, 0.95 * t_ref - first)))
        delay = time.monotonic() - start
        finished = proc.poll() is not None
        proc.send_signal(signal.SIGKILL)
        rc = proc.wait()
        files = checkpoint.checkpoint_files(out)
        entry = {"kill_after_s": delay, "under_way_after_s": first, "exit_code": rc, "finished_before_kill": finished,
                 "last_checkpoint_step": int(files[-1].stem[5:]) if files else None}
        entry["left_behind"] = check_readable(out)
        status = json.loads((out / "summary.json").read_text())["status"]
        assert status == ("completed" if rc == 0 else "running"), f"a killed run's summary.json says {status!r}"
        # (no checkpoint yet: --resume starts the run again from the beginning)
        resumed = subprocess.run(emps_cmd("run", "--resume", str(out), "--quiet"))
        entry["resume_exit_code"] = resumed.returncode
        entry["identical"] = compare(work / "reference", out)
        passed = resumed.returncode == 0 and all(entry["identical"].values())
        entry["passed"] = passed
        ok &= passed
        report["kills"].append(entry)
        print(f"kill {k}: SIGKILL after {delay:.2f} s (exit {rc}), last checkpoint at step "
              f"{entry['last_checkpoint_step']}, left {entry['left_behind']['probe_rows']} probe rows, "
              f"{entry['left_behind']['vtu_files']} VTU, {entry['left_behind']['png_files']} PNG, all readable; "
              f"resumed (exit {resumed.returncode}): "
              f"{'identical' if passed else 'DIFFERENT: ' + str(entry['identical'])}")
    (work / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    print("PASS" if ok else "FAIL", f"(report in {work / 'report.json'})")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
