"""PySPH 1.0b2's WCSPH dam break beside emps's, at matching particle counts, in one run.

    python benchmarks/peers/pysph_dambreak.py [--sizes 0.012 0.002] [--threads 1 2] [--steps 300]

PySPH is installed (``pip install pysph==1.0b2``) into its own virtual environment
(``benchmarks/peers/.venv-pysph`` by default, ignored by git); it is never a dependency of emps.
For each emps resolution l0 the script finds PySPH's particle spacing dx whose dam break has the
same number of particles (fluid + boundary, within 2 %), then for each thread count runs PySPH's
``dam_break_2d`` example (scheme ``wcsph``, OpenMP) twice, the first run compiling its kernels and
the second timed ("Run took", PySPH's own time of the solver loop), and emps's dam break at l0
(``emps.bench``: time loop of the fast engine, kernels compiled and cached), both for the same
number of steps. The stock example sets m = 0.9 kg and h = 0.039 m, its values for dx = 0.03,
whatever ``--dx`` says; the driver written here sets h = 1.3 dx (``--hdx``) and m = rho dx^2, as
the example does for its default dx, or the comparison would be meaningless.

Writes ``peers.json`` in ``--out`` and prints a table with the ratio of the rates
(particle-steps per second of emps / of PySPH).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PYSPH = "pysph==1.0b2"

# The PySPH driver: the stock example with h and m set from dx. Written next to the runs.
DRIVER = '''
import json
import sys

from pysph.examples.dam_break_2d import DamBreak2D, ro


class MatchedDamBreak2D(DamBreak2D):
    """dam_break_2d with h = hdx * dx and m = rho dx^2 for every particle (the stock example
    keeps h and m of dx = 0.03)."""

    def create_particles(self):
        arrays = super().create_particles()
        for pa in arrays:
            pa.h[:] = self.h
            pa.m[:] = ro * self.dx * self.dx
        self.n_particles = sum(pa.get_number_of_particles() for pa in arrays)
        return arrays


if __name__ == "__main__":
    app = MatchedDamBreak2D()
    app.run()
    print("PEER_RESULT " + json.dumps({"particles": app.n_particles, "steps": app.solver.count,
                                       "t_end": app.solver.t, "dx": app.dx, "h": app.h}))
'''

COUNTER = '''
import sys, json
from pysph.examples.dam_break_2d import container_width, container_height, fluid_column_width, fluid_column_height
from pysph.tools.geometry import get_2d_tank, get_2d_block


def count(dx):
    xt, yt = get_2d_tank(dx=dx, length=container_width, height=container_height, base_center=[2, 0], num_layers=4)
    xf, yf = get_2d_block(dx=dx, length=fluid_column_width, height=fluid_column_height, center=[0.5, 1])
    return len(xt) + len(xf)


target = int(sys.argv[1])
lo, hi = 0.001, 0.2  # count(lo) > target > count(hi)
for _ in range(60):
    mid = (lo * hi) ** 0.5
    if count(mid) > target:
        lo = mid
    else:
        hi = mid
best = min((lo, hi), key=lambda d: abs(count(d) - target))
print(json.dumps({"dx": best, "particles": count(best)}))
'''


def ensure_venv(venv: Path) -> Path:
    py = venv / "bin" / "python"
    if py.exists() and subprocess.run([str(py), "-c", "import pysph"], capture_output=True).returncode == 0:
        return py
    print(f"installing {PYSPH} into {venv} (a few minutes: it builds Cython extensions)", flush=True)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "-q", PYSPH], check=True)
    return py


def emps_particles(l0: float, radius: float) -> int:
    from emps.bench import _case
    from emps.runtime.simulation import Simulation

    return Simulation(_case(l0, radius, "particles")).particles.n_total


def run_pysph(py: Path, work: Path, dx: float, threads: int, steps: int) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    out = work / f"pysph_dx{dx:.6f}"
    cmd = [str(py), str(work / "pysph_dam_break_matched.py"), "--dx", repr(dx), "--openmp", "--disable-output",
           "--max-steps", str(steps), "--tf", "100", "-d", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise RuntimeError(f"PySPH failed: {r.stderr.strip()[-2000:]}")
    took = re.findall(r"Run took: ([0-9.]+) secs", r.stdout + r.stderr)
    res = json.loads(re.findall(r"PEER_RESULT (.*)", r.stdout)[-1])
    res["loop_s"] = float(took[-1])
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[0.012, 0.002], metavar="L0",
                    help="emps resolutions l0 (m); PySPH gets the same particle count")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--radii", type=float, nargs="+", default=[3.5, 2.1], help="emps re / l0")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=1, help="timed runs of each; the fastest is kept")
    ap.add_argument("--venv", default=str(HERE / ".venv-pysph"))
    ap.add_argument("--out", default="runs/peers")
    a = ap.parse_args(argv)
    out = Path(a.out).resolve()
    work = out / "work"
    work.mkdir(parents=True, exist_ok=True)
    (work / "pysph_dam_break_matched.py").write_text(DRIVER)
    (work / "count_particles.py").write_text(COUNTER)
    py = ensure_venv(Path(a.venv))
    from emps.bench import _spawn

    rows = []
    for l0 in a.sizes:
        n_emps = emps_particles(l0, a.radii[0])
        m = json.loads(subprocess.run([str(py), str(work / "count_particles.py"), str(n_emps)], capture_output=True,
                                      text=True, check=True).stdout)
        dx = m["dx"]
        run_pysph(py, work, dx, max(a.threads), 5)  # compiles PySPH's kernels (cached in ~/.pysph)
        for thr in a.threads:
            ps = min((run_pysph(py, work, dx, thr, a.steps) for _ in range(a.repeat)), key=lambda r: r["loop_s"])
            ps_rate = ps["particles"] * ps["steps"] / ps["loop_s"]
            for radius in a.radii:
                cfg = {"l0": l0, "radius": radius, "wall": "particles", "threads": thr, "steps": a.steps, "warmup": 20}
                em = min((_spawn(cfg, 3600) for _ in range(a.repeat)), key=lambda r: r["loop_s"])
                row = {"l0_m": l0, "threads": thr, "radius": radius, "emps_particles": em["particles"],
                       "emps_steps": em["steps"], "emps_loop_s": em["loop_s"],
                       "emps_particle_steps_per_s": em["particle_steps_per_s"], "pysph_dx_m": dx,
                       "pysph_particles": ps["particles"], "pysph_steps": ps["steps"], "pysph_loop_s": ps["loop_s"],
                       "pysph_particle_steps_per_s": ps_rate, "ratio": em["particle_steps_per_s"] / ps_rate}
                rows.append(row)
                print(f"l0 {l0:.4f} m, {thr} thread(s), emps re {radius} l0: emps {em['particles']} particles "
                      f"{row['emps_particle_steps_per_s'] / 1e6:.2f} M p-steps/s; PySPH dx {dx:.5f} m "
                      f"{ps['particles']} particles {ps_rate / 1e6:.2f} M p-steps/s; ratio {row['ratio']:.1f}",
                      flush=True)
    meta = {"command": "python benchmarks/peers/pysph_dambreak.py " + " ".join(sys.argv[1:]), "pysph": PYSPH,
            "steps": a.steps, "date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()}
    (out / "peers.json").write_text(json.dumps({"meta": meta, "results": rows}, indent=1) + "\n")
    print(f"\n{'l0 (m)':>8s} {'thr':>3s} {'re/l0':>5s} {'emps N':>7s} {'emps M/s':>9s} {'PySPH N':>8s} "
          f"{'PySPH M/s':>9s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['l0_m']:8.4f} {r['threads']:3d} {r['radius']:5.1f} {r['emps_particles']:7d} "
              f"{r['emps_particle_steps_per_s'] / 1e6:9.2f} {r['pysph_particles']:8d} "
              f"{r['pysph_particle_steps_per_s'] / 1e6:9.2f} {r['ratio']:6.1f}")
    print(f"wrote {out / 'peers.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
