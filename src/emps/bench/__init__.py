"""``emps bench``: the dam break at several resolutions, radii, wall models and thread counts
(``--case dambreak3d``: the 3D SPHERIC Test 2 dam break with its box, at about 26k, 110k and 300k
particles by default). ``--device cuda``: the GPU engine (``emps.gpu``), at about 70k to 1.1M
particles, with the memory bandwidth it reaches against the GPU's peak.

Each configuration runs in its own process (so that its peak memory and thread count are its
own): set-up, compile (or load the compiled kernels from the cache), ``warmup`` steps untimed,
then ``steps`` steps of the time loop timed (no outputs, no probes). Reported per configuration:
particles (all kinds), steps, wall seconds of the timed loop, compile seconds, particle-steps per
second, nanoseconds per particle-step (wall, and CPU time of all threads: on a busy machine the
latter is the cost of the work itself), list rebuilds, peak resident memory of the process and the
bytes per particle allocated by emps (numpy arrays, tracemalloc peak). Results go to
``bench.json`` and ``bench.png`` (cost per particle-step against particles; it should be flat)
in the output folder, and a table is printed. Timings on a shared machine are noisy:
``--repeat`` runs each configuration several times and keeps the fastest.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

SIZES = (0.012, 0.006, 0.003, 0.002, 0.0015, 0.00075)  #: l0 (m); 0.002 is the ~25k-particle size
#: ``--case dambreak3d`` (SPHERIC Test 2 with its box): l0 (m) of about 26k, 110k and 300k particles
SIZES_3D = (0.04, 0.022, 0.015)
#: ``--device cuda``: about 70k, 280k and 1.1M particles in 2D; 110k, 300k and 1.1M in 3D
SIZES_CUDA = (0.0012, 0.0006, 0.0003)
SIZES_CUDA_3D = (0.022, 0.015, 0.01)
DEVICES = ("cpu", "cuda")
BENCH_CASES = ("dambreak", "dambreak3d")
RADII = (2.1, 3.5)  #: re / l0, the same for the three operators
THREADS = (1, 2)


def _case(l0: float, radius: float, wall: str, case: str = "dambreak", device: str = "cpu"):
    from emps.case.schema import load_case, read_case_dict

    data, _ = read_case_dict(case)
    data.pop("probes", None)
    data["output"] = {"vtu": False, "snapshots": False}
    data["time"]["end"] = 1e9
    return load_case(data, {"resolution.l0": l0, "kernel.radius_density": radius, "kernel.radius_gradient": radius,
                            "kernel.radius_laplacian": radius, "wall.model": wall, "run.device": device})


def run_one(l0: float, radius: float, wall: str, threads: int, steps: int, warmup: int, case: str = "dambreak",
            device: str = "cpu") -> dict:
    """One configuration in this process (``threads`` must not exceed NUMBA_NUM_THREADS). With
    ``device = "cuda"`` the row also has the estimated memory traffic of a step and the GPU's
    bandwidth use against its peak (``emps.gpu.bench``)."""
    import math
    import resource
    import tracemalloc

    import numba

    numba.set_num_threads(threads)
    from emps.runtime.simulation import Simulation

    case_name = case
    case = _case(l0, radius, wall, case_name, device)
    t0 = time.perf_counter()
    Simulation(case).compile()  # compile or load the kernels (on a throw-away copy)
    compile_s = time.perf_counter() - t0
    tracemalloc.start()  # from here: what one simulation of this size allocates
    sim = Simulation(case)

    def advance(n):
        sim.advance_engine(math.inf, max_steps=n)
    advance(warmup)
    b0 = sim.list_builds[0]
    t0, c0 = time.perf_counter(), time.process_time()
    advance(steps)
    loop_s = time.perf_counter() - t0
    cpu_s = time.process_time() - c0  # all threads' CPU time: on a busy machine, the work itself
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    p = sim.particles
    n = p.n_total - p.n_out
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return {"case": case_name, "l0_m": l0, "radius": radius, "wall": wall, "threads": threads, "n_fluid": p.n_fluid,
            "n_wall": p.n_wall, "n_dummy": p.n_dummy, "particles": n, "steps": steps, "warmup_steps": warmup,
            "loop_s": loop_s, "compile_s": compile_s, "particle_steps_per_s": n * steps / loop_s,
            "ns_per_particle_step": loop_s / (n * steps) * 1e9, "cpu_s": cpu_s,
            "cpu_ns_per_particle_step": cpu_s / (n * steps) * 1e9, "rebuilds": sim.list_builds[0] - b0,
            "early_rebuilds": sim.list_builds[1], "peak_rss_MB": rss / 2**20,
            "emps_bytes_per_particle": peak / p.n_total, "t_end_s": sim.t, "device": device,
            **(_gpu_columns(sim, n * steps / loop_s) if device == "cuda" else {})}


def _gpu_columns(sim, rate: float) -> dict:
    from emps.gpu.bench import bandwidth

    return bandwidth(sim.engine, rate)


def _spawn(cfg: dict, timeout: float) -> dict:
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(max(cfg["threads"], int(env.get("NUMBA_NUM_THREADS", "0") or 0)))
    cmd = [sys.executable, "-m", "emps.bench", "--one", json.dumps(cfg)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if r.returncode != 0:
        why = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode
        raise RuntimeError(f"configuration {cfg} failed: {why}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def _in_process(cfg: dict) -> dict:
    import gc

    r = run_one(cfg["l0"], cfg["radius"], cfg["wall"], cfg["threads"], cfg["steps"], cfg["warmup"], cfg["case"],
                cfg["device"])
    gc.collect()  # (the last configuration's device arrays go)
    return r


def _host_check(threads: int, timeout: float = 300) -> dict | None:
    """``hostcheck.efficiency`` in its own process with ``threads`` numba threads (None if it
    could not run)."""
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(threads)
    cmd = [sys.executable, "-m", "emps.bench", "--host-check", str(threads)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
        return json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else None
    except (subprocess.TimeoutExpired, ValueError, IndexError):
        return None


def speedups(rows: list[dict]) -> list[dict]:
    """Speed-up of every multi-thread row over the 1-thread row of the same configuration
    (time-loop wall seconds)."""
    def config(r):
        return r.get("case"), r["l0_m"], r["radius"], r["wall"]

    one = {config(r): r for r in rows if r["threads"] == 1}
    res = []
    for r in rows:
        base = one.get(config(r))
        if r["threads"] > 1 and base is not None:
            res.append({"l0_m": r["l0_m"], "radius": r["radius"], "wall": r["wall"], "threads": r["threads"],
                        "particles": r["particles"], "speedup": base["loop_s"] / r["loop_s"]})
    return res


def _host_line(h: dict | None, when: str) -> str:
    if h is None:
        return f"host check ({when}): could not run"
    return (f"host check ({when}): {h['threads']} threads each doing one thread's work run at {h['median']:.2f} "
            f"(range {h['min']:.2f}-{h['max']:.2f}) of one thread's speed: a gather-bound loop like the engine's "
            f"passes can gain at most {h['threads'] * h['median']:.2f}x from {h['threads']} threads on this host now")


def default_walls() -> list[str]:
    from emps.walls import WALL_MODELS

    return list(WALL_MODELS)


def table(rows: list[dict]) -> str:
    head = (f"{'l0 (m)':>8s} {'re/l0':>5s} {'wall':>10s} {'thr':>3s} {'particles':>9s} {'steps':>6s} {'loop s':>8s} "
            f"{'compile s':>9s} {'M p-steps/s':>11s} {'ns/p-step':>9s} {'cpu ns':>7s} {'rebuilds':>8s} {'peak MB':>8s} "
            f"{'B/particle':>10s}")
    gpu = any(r.get("device") == "cuda" for r in rows)
    if gpu:
        head += f" {'GB/s':>6s} {'% peak':>6s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        wall = r["wall"]
        lines.append(f"{r['l0_m']:8.5f} {r['radius']:5.1f} {wall:>10s} {r['threads']:3d} {r['particles']:9d} "
                     f"{r['steps']:6d} {r['loop_s']:8.3f} {r['compile_s']:9.2f} "
                     f"{r['particle_steps_per_s'] / 1e6:11.2f} "
                     f"{r['ns_per_particle_step']:9.1f} {r['cpu_ns_per_particle_step']:7.0f} {r['rebuilds']:8d} "
                     f"{r['peak_rss_MB']:8.0f} "
                     f"{r['emps_bytes_per_particle']:10.0f}"
                     + (f" {r.get('achieved_GB_s', float('nan')):6.0f} "
                        f"{r.get('peak_fraction', float('nan')) * 100:6.1f}" if gpu else ""))
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    """Cost per particle-step against particles: wall time (left) and CPU time of all threads
    (right; on a busy machine, the cost of the work itself)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), dpi=110, sharey=True)
    keys = sorted({(r["radius"], r["wall"], r["threads"]) for r in rows})
    for ax, key, what in ((axes[0], "ns_per_particle_step", "wall time"),
                          (axes[1], "cpu_ns_per_particle_step", "CPU time, all threads")):
        for radius, wall, thr in keys:
            sel = sorted((r for r in rows if (r["radius"], r["wall"], r["threads"]) == (radius, wall, thr)),
                         key=lambda r: r["particles"])
            ax.plot([r["particles"] for r in sel], [r.get(key, float("nan")) for r in sel],
                    "o-" if thr > 1 else "s--", label=f"re = {radius} l0, {wall}, {thr} thread{'s' if thr > 1 else ''}")
        ax.set_xscale("log")
        ax.set_ylim(bottom=0)
        ax.set_xlabel("particles (fluid + wall + dummy)")
        ax.set_title(f"cost per particle-step, {what}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("ns per particle-step (time loop)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"emps {rows[0].get('case', 'dambreak') if rows else 'dambreak'} (lower is better; flat = scales)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--case", default="dambreak", choices=BENCH_CASES,
                   help="dambreak (2D, default) or dambreak3d (SPHERIC Test 2, 3D)")
    p.add_argument("--sizes", type=float, nargs="+", default=None, metavar="L0",
                   help=f"particle spacings l0 (m) (default: {' '.join(map(str, SIZES))}; "
                        f"3D: {' '.join(map(str, SIZES_3D))})")
    p.add_argument("--radii", type=float, nargs="+", default=list(RADII), metavar="R", help="re / l0 of all operators")
    p.add_argument("--threads", type=int, nargs="+", default=list(THREADS), metavar="N")
    p.add_argument("--walls", nargs="+", default=None, metavar="MODEL",
                   help="wall models (default: all)")
    p.add_argument("--steps", type=int, default=300, help="timed steps per configuration (default 300)")
    p.add_argument("--warmup", type=int, default=20, help="untimed steps before (default 20)")
    p.add_argument("--repeat", type=int, default=1, help="runs per configuration; the fastest is kept")
    p.add_argument("--out", default="runs/bench", help="folder for bench.json and bench.png (default runs/bench)")
    p.add_argument("--quick", action="store_true", help="only the three coarsest sizes, 100 steps")
    p.add_argument("--device", default="cpu", choices=DEVICES,
                   help="cpu (default) or cuda: the GPU engine (needs the cuda extra and a GPU; the multi-layer "
                        "wall only; reports the memory bandwidth it reaches against the GPU's peak)")


def check_arguments(args) -> None:
    """Fill in the defaults that depend on other arguments (sizes, walls) and raise ``CaseError``
    (one line) for an argument out of range."""
    from emps.errors import CaseError
    from emps.walls import WALL_MODELS

    cuda = getattr(args, "device", "cpu") == "cuda"
    if args.sizes is None:
        if cuda:
            args.sizes = list(SIZES_CUDA_3D if args.case == "dambreak3d" else SIZES_CUDA)
        else:
            args.sizes = list(SIZES_3D if args.case == "dambreak3d" else SIZES)
    if args.quick:
        if cuda:
            floor = 0.015 if args.case == "dambreak3d" else 0.0006
        else:
            floor = 0.022 if args.case == "dambreak3d" else 0.003
        args.sizes = [s for s in args.sizes if s >= floor] or args.sizes[:3]
        args.steps = min(args.steps, 100)
    for s in args.sizes:
        if not (0.0002 <= s <= 0.05):
            raise CaseError(f"--sizes: l0 = {s} m is outside 0.0002..0.05 m")
        if args.case == "dambreak3d" and s < 0.01:
            raise CaseError(f"--sizes: l0 = {s} m gives millions of particles in dambreak3d; use l0 >= 0.01 m")
    for r in args.radii:
        if not (1.0 < r <= 8.0):
            raise CaseError(f"--radii: re/l0 = {r} is outside (1, 8]")
    cpus = os.cpu_count() or 1
    for t in args.threads:
        if not (1 <= t <= cpus):
            raise CaseError(f"--threads: {t} is outside 1..{cpus} (this machine's CPUs)")
    if args.walls is None:
        args.walls = ["particles"] if cuda else default_walls()
    if cuda:
        if args.walls != ["particles"]:
            raise CaseError("--walls: the GPU engine has the multi-layer wall only (--walls particles)")
        args.threads = [1]  # (the host only launches kernels)
        from emps.gpu import check_available

        check_available()
    for w in args.walls:
        if w not in WALL_MODELS:
            raise CaseError(f"--walls: unknown wall model '{w}'; choose from {', '.join(WALL_MODELS)}")
    if args.steps < 1 or args.warmup < 0 or args.repeat < 1:
        raise CaseError("--steps and --repeat must be at least 1, --warmup at least 0")


def main_bench(args) -> int:
    check_arguments(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    import numba

    meta = {"command": "emps bench " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["bench"] else "emps bench",
            "cpu_count": os.cpu_count(), "numba": numba.__version__, "python": sys.version.split()[0],
            "load_average_start": os.getloadavg()}
    multi = max(args.threads)
    if multi > 1:  # what the host allows threads to gain, before and after (it drifts)
        meta["host_check_start"] = _host_check(multi)
        print(_host_line(meta["host_check_start"], "start"), flush=True)
    for l0 in args.sizes:
        for radius in args.radii:
            for wall in args.walls:
                for thr in args.threads:
                    cfg = {"l0": l0, "radius": radius, "wall": wall, "threads": thr, "steps": args.steps,
                           "warmup": args.warmup, "case": args.case, "device": args.device}
                    best = None
                    for _ in range(args.repeat):
                        # the GPU's configurations in this process: its kernels compile once per dimension
                        r = _in_process(cfg) if args.device == "cuda" else _spawn(cfg, timeout=3600)
                        if best is None or r["loop_s"] < best["loop_s"]:
                            best = r
                    best["repeats"] = args.repeat
                    rows.append(best)
                    print(table([best]).splitlines()[-1] if len(rows) > 1 else table([best]), flush=True)
    meta["load_average_end"] = os.getloadavg()
    if multi > 1:
        meta["host_check_end"] = _host_check(multi)
    ups = speedups(rows)
    (out / "bench.json").write_text(json.dumps({"meta": meta, "results": rows, "speedups": ups}, indent=1) + "\n")
    plot(rows, out / "bench.png")
    print()
    print(table(rows))
    if ups:
        print()
        for u in ups:
            print(f"speed-up on {u['threads']} threads: l0 = {u['l0_m']} m, re = {u['radius']} l0, {u['wall']}, "
                  f"{u['particles']} particles: {u['speedup']:.2f}")
        print(_host_line(meta.get("host_check_start"), "start"))
        print(_host_line(meta.get("host_check_end"), "end"))
    if args.device == "cuda" and rows:
        print(f"\nGPU: {rows[-1].get('gpu', '?')}, "
              f"peak memory bandwidth {rows[-1].get('peak_GB_s', float('nan')):.0f} GB/s; "
              "GB/s: the estimated memory traffic of a step (emps.gpu.bench) times the steps per second")
    print(f"\nwrote {out / 'bench.json'} and {out / 'bench.png'}")
    return 0


def main(argv=None) -> int:
    from emps.cache import configure
    from emps.errors import ArgumentParser

    configure()  # (before the first import of compiled code: emps/cache.py)
    ap = ArgumentParser(prog="python -m emps.bench")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--host-check", type=int, help=argparse.SUPPRESS)
    add_arguments(ap)
    args = ap.parse_args(argv)
    if args.host_check:
        from emps.bench.hostcheck import efficiency

        print(json.dumps(efficiency(args.host_check)))
        return 0
    if args.one:
        c = json.loads(args.one)
        print(json.dumps(run_one(c["l0"], c["radius"], c["wall"], c["threads"], c["steps"], c["warmup"],
                                 c.get("case", "dambreak"), c.get("device", "cpu"))))
        return 0
    from emps.errors import CaseError

    try:
        return main_bench(args)
    except CaseError as e:
        sys.stderr.write(f"emps: error: {e}\n")
        return 2

