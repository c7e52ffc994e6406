"""Command line: ``emps run``, ``emps cases``, ``emps validate``, ``emps sweep``, ``emps wallfit``, ``emps bench``,
``emps animate``.

Exit codes: 0 success, 1 the run went unstable or failed (an output could not be written), 2 bad
input (one line on stderr naming the key and what is wrong; also an output folder that already
holds a run, without ``--overwrite``, or that another live run holds locked), 130 interrupted by
Ctrl-C (SIGINT), 143 by SIGTERM (both after a checkpoint: ``emps run --resume DIR`` continues).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from emps._version import __version__
from emps.cache import configure
from emps.errors import ArgumentParser, CaseError, one_line
from emps.outputs import runfolder as rf


def _parser() -> argparse.ArgumentParser:
    from emps.validation import VALIDATORS

    p = ArgumentParser(prog="emps", description="Explicit MPS solver for free-surface flow")
    p.add_argument("--version", action="version", version=f"emps {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=ArgumentParser)
    r = sub.add_parser("run", help="run a case")
    r.add_argument("case", nargs="?", help="built-in case name or path to a .toml case file "
                   "(with --resume: optional, and it must be the case of the run)")
    r.add_argument("--out", help="output folder (default runs/<case>)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted name, e.g. --set time.end=0.5")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    r.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint, or start it "
                   "again when it has none (--set may change only time.end, time.max_steps, checkpoint.* and limits.*)")
    r.add_argument("--overwrite", action="store_true", help="replace the run already in the output folder")
    sub.add_parser("cases", help="list the built-in cases")
    v = sub.add_parser("validate",
                       help="run a built-in case (or read a finished run) and compare it with experiment/theory")
    v.add_argument("case", help=f"one of the validated cases: {', '.join(VALIDATORS)} (or a case file of that name)")
    v.add_argument("--out", help="output folder (default runs/<case>, or the --from folder)")
    v.add_argument("--from", dest="from_run", metavar="RUN_DIR",
                   help="validate this completed run instead of running (it is only read)")
    v.add_argument("--overwrite", action="store_true", help="replace the run already in the output folder")
    v.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted name")
    v.add_argument("--quiet", action="store_true", help="no progress bar, no metric lines")
    w = sub.add_parser("sweep", help="run every combination of parameter values (local processes or a Dask cluster)")
    w.add_argument("case", help="built-in case name or path to a .toml case file")
    w.add_argument("--param", dest="params", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a swept key and its values; several --param give every combination")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key in every variant")
    w.add_argument("--out", help="sweep folder (default sweeps/<case>)")
    w.add_argument("--workers", type=int, help="local worker processes (default: the number of cores)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler, e.g. tcp://127.0.0.1:8786")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    f = sub.add_parser("wallfit", help="fit the report's wall polynomials (eq 19, 21) to a multi-layer run")
    f.add_argument("case", help="built-in case name or path to a .toml case file")
    f.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted name")
    f.add_argument("--time", type=float, default=None, help="simulated time to sample, s (default: min(time.end, 1))")
    f.add_argument("--every", type=int, default=10, help="steps between samples (default 10)")
    f.add_argument("--out", help="JSON file for wall.polynomial_file (default runs/<case>/wallfit.json)")
    from emps.bench import add_arguments

    add_arguments(sub.add_parser("bench", help="time the dam break at several sizes, radii and thread counts"))
    a = sub.add_parser("animate", help="an animation (MP4 or GIF) of a run from its VTU frames")
    try:
        from emps.outputs.animation import add_arguments as animation_arguments
    except ImportError:  # (the module is not there: the command says so)
        a.add_argument("run_dir", metavar="RUN_DIR")
    else:
        animation_arguments(a)
    return p


def cmd_cases(args) -> int:
    from emps.case.schema import builtin_cases, read_case_dict

    for name, path in sorted(builtin_cases().items()):
        data, _ = read_case_dict(path)
        print(f"{name:14s} {data.get('case', {}).get('description', '')}")
    return 0


def cmd_run(args) -> int:
    from emps.case.schema import load_case
    from emps.outputs.runfolder import refuse_existing
    from emps.runtime.checkpoint import CheckpointError
    from emps.runtime.loop import announce_compile, interruptible
    from emps.runtime.simulation import Simulation

    if args.resume is not None:
        if args.out is not None:
            raise CaseError("--out: not with --resume (the run continues in its own folder)")
        if args.overwrite:
            raise CaseError("--overwrite: not with --resume (the run continues in its own folder)")
        try:
            with interruptible():  # (the set-up compiles small kernels on a cold cache)
                sim = Simulation.from_checkpoint(args.resume, args.case, args.overrides, progress=not args.quiet)
        except CheckpointError as e:
            raise CaseError(f"--resume '{args.resume}': {e}") from None
        out = Path(args.resume)
    else:
        if args.case is None:
            raise CaseError("run: a case is needed (a built-in name or a .toml file), or --resume DIR")
        case = load_case(args.case, args.overrides)
        out = Path(args.out) if args.out is not None else Path("runs") / case.case.name
        if not args.overwrite:  # before the set-up (which may compile): refused at once
            refuse_existing(out, f"continue it with emps run --resume {out}, or " if _resumable(out) else "")
        announce_compile(case, not args.quiet)
        with interruptible():
            sim = Simulation(case)
    try:
        res = sim.run(out, progress=not args.quiet, overwrite=args.overwrite or args.resume is not None)
    except CheckpointError as e:
        raise CaseError(f"--resume '{args.resume}': {e}") from None
    s = res.summary
    if res.status == "unstable":
        sys.stderr.write(f"emps: run unstable: {one_line(s['message'])}\nemps: outputs kept in {one_line(res.out)}\n")
    elif res.status == "failed":
        sys.stderr.write(f"emps: run failed: {one_line(s['message'])}\nemps: outputs kept in {one_line(res.out)}\n")
    elif res.status == "interrupted":
        sys.stderr.write(f"emps: {one_line(s['message'])}; outputs kept in {one_line(res.out)}\n")
    elif not args.quiet:
        print(f"{s['case']}: {s['status']}, {s['steps']} steps to t = {s['t_end']:.4g} s, "
              f"{s['n_fluid']} fluid + {s['n_wall']} wall + {s['n_dummy']} dummy particles, "
              f"loop {s['wall_time_s']:.2f} s, compile {s['compile_time_s']:.2f} s, "
              f"{s['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s, {_left(s['n_out'])} -> {res.out}")
        if s["message"]:
            print(f"emps: {s['message']}")
    return res.exit_code


def _left(n: int) -> str:
    """The summary line's words for the fluid particles that left the domain."""
    if n == 0:
        return "no particle left the domain"
    return f"{n} splash particle{'s' if n != 1 else ''} left the domain (particles_out.csv)"


def _resumable(out: Path) -> bool:
    from emps.outputs.runfolder import read_status

    status = read_status(out)[0]
    return status in ("running", "interrupted", "failed") or (status is None and (out / rf.CHECKPOINTS).is_dir())


def _covers(res) -> str:
    """", covering t = 0 to T s of the case's END s" when the run stopped before the case's end."""
    import json

    try:
        doc = json.loads((res.out / rf.VALIDATION).read_text(encoding="utf-8"))
        t, end = float(doc["t_end"]), float(doc["case_end_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return ""
    return f", covering t = 0 to {t:.4g} s of the case's {end:g} s" if t < end * (1 - 1e-9) else ""


def cmd_validate(args) -> int:
    from emps.validation import validate

    res = validate(args.case, out=args.out, from_run=args.from_run, overrides=args.overrides, progress=not args.quiet,
                   overwrite=args.overwrite)
    if not args.quiet:
        for k, m in res.metrics.items():
            ref = f" (reference {m['reference']:.4g})" if m.get("reference") is not None else ""
            ok = "" if "pass" not in m else ("  ok" if m["pass"] else f"  FAILS the bound {m['bound']:g}")
            val = "n/a" if m["value"] is None else f"{m['value']:.4g}"
            print(f"{k:28s} {val} {m['unit'] if m['unit'] != '1' else ''}{ref}{ok}")
        print(f"{res.case}: run {res.status}{_covers(res)}; validation.json and report.md -> {res.out}")
    if res.status == "unstable":
        sys.stderr.write(f"emps: the run went unstable; metrics cover the part that ran ({res.out})\n")
        return 1
    return 0 if res.status == "completed" else 130


def cmd_sweep(args) -> int:
    from emps.validation.sweep import sweep

    res = sweep(args.case, args.params, args.overrides, out=args.out, workers=args.workers, scheduler=args.scheduler,
                progress=not args.quiet)
    bad = [r for r in res.rows if r["status"] != "completed"]
    if not args.quiet:
        print(f"{len(res.rows)} variants ({len(res.rows) - len(res.ran)} resumed, {len(bad)} not completed) "
              f"-> {res.csv}")
    for r in bad:
        sys.stderr.write(f"emps: variant {r['variant']}: {r['status']}: {r['message']}\n")
    return 1 if bad else 0


def _wallfit_samples(case, t_end: float, every: int, progress=None):
    """Run ``case`` with the multi-layer wall to ``t_end`` and sample, every ``every`` steps, the
    removed layers' density at the fluid particles within the band of a wall, by direct summation
    (a KD-tree over the removed layers). Returns ``(samples, points, z, model)``."""
    from scipy.spatial import cKDTree

    from emps.case.schema import load_case
    from emps.particles import FLUID
    from emps.physics.kernel import weight_np
    from emps.runtime.simulation import Simulation
    from emps.walls.one_layer.model import OneLayerWall
    from emps.walls.one_layer.wallfit import _below_wall_tops, classify

    data = case.model_dump(mode="json")
    data["wall"]["model"] = "particles"
    data["time"]["end"] = t_end
    multi = Simulation(load_case(data))
    one = OneLayerWall(case)
    l0, d = one.l0, one.dim
    re_n = case.kernel.radius_density * l0
    band = case.kernel.radius_density - 1.5
    removed = one.geometry.virtual_points()
    tree = cKDTree(removed)
    p = multi.particles
    pts = []
    while multi.t < t_end * (1 - 1e-12):
        multi.advance_engine(t_end, max_steps=every)
        multi.check()
        if multi.steps % every == 0:
            xf = p.x[: p.n_fluid][p.kind[: p.n_fluid] == FLUID]
            xf = xf[_below_wall_tops(one, xf)]
            k, _ = classify(one.geometry, xf, band, d)
            pts.append(xf[k > 0].copy())
            if progress:
                progress(multi.t)
    x = np.concatenate(pts) if pts else np.zeros((0, d))
    z = np.zeros(len(x))
    for a, nb in enumerate(tree.query_ball_point(x, re_n)):
        if nb:
            r = np.sqrt(((removed[nb] - x[a]) ** 2).sum(axis=1))
            z[a] = np.where(r < re_n, weight_np(1.0 / r, re_n), 0.0).sum()
    k, s = classify(one.geometry, x, band, d)
    samples = {kk: (s[k == kk, :kk], z[k == kk]) for kk in range(1, d + 1)}
    return samples, x, z, one, multi.steps


def cmd_wallfit(args) -> int:
    """``emps wallfit``: run the case with the multi-layer wall, fit the report's wall polynomials
    (eq 19, 21) to the removed layers' density at the fluid particles (``walls.one_layer.wallfit``),
    print them against the exact table and write them for ``wall.polynomial_file``."""
    import sys

    from emps.case.schema import load_case
    from emps.physics.kernel import initial_number_density
    from emps.runtime.results import RunUnstable
    from emps.walls.one_layer.wallfit import REL_FLOOR, classify, exact_density, fit, monomials, relative_errors

    case = load_case(args.case, args.overrides)
    t_end = args.time if args.time is not None else min(case.time.end, 1.0)
    if not t_end > 0:
        raise CaseError(f"--time {args.time}: must be positive")
    if args.every < 1:
        raise CaseError(f"--every {args.every}: must be at least 1")
    out = Path(args.out) if args.out else Path("runs") / case.case.name / "wallfit.json"
    try:
        samples, x, z, one, steps = _wallfit_samples(case, t_end, args.every)
    except RunUnstable as e:
        sys.stderr.write(f"emps: run unstable: {e}\n")
        return 1
    d = one.dim
    n0 = initial_number_density(case.kernel.radius_density, d)
    poly = fit(samples, d, case.kernel.radius_density, one.equivalent_total_layers, n0,
               f"emps wallfit {case.case.name}: particles run to t = {t_end:g} s, every {args.every} steps")
    z_exact = exact_density(one, x) if len(x) else np.zeros(0)
    k, _ = classify(one.geometry, x, case.kernel.radius_density - 1.5, d)
    names = {1: "one wall (eq 19)", 2: "two walls (eq 21)", 3: "three walls"}
    print(f"emps wallfit: {case.case.name}, {d}D, l0 = {one.l0:g} m, re_n = {case.kernel.radius_density:g} l0, "
          f"{one.equivalent_total_layers} wall layers; {steps} steps to t = {t_end:g} s, {len(z)} samples")
    print("Z = removed layers' number density at a fluid particle; s = distance to the wall line / l0")
    for kk, c in sorted(poly.coefs.items()):
        terms = " + ".join(f"({v:.6g})" + "".join(f" s{a + 1}^{e}" if e > 1 else (f" s{a + 1}" if e else "")
                                                   for a, e in enumerate(ex)) for v, ex in zip(c, monomials(kk)))
        print(f"  {names[kk]}: Z = {terms}".replace("s1", "s" if kk == 1 else "s1"))
    print(f"max relative error |Z - Z_run| / Z_run (samples with Z_run >= {REL_FLOOR:.0%} n0), "
          "and max |Z - Z_run| / n0:")
    print(f"  {'':18s} {'samples':>8s} {'polynomial':>12s} {'exact table':>12s} {'poly / n0':>10s} {'table / n0':>10s}")
    for kk in sorted(poly.coefs):
        sel = k == kk
        rel_t, abs_t = relative_errors(z[sel], z_exact[sel], n0)
        print(f"  {names[kk]:18s} {poly.n_samples[kk]:8d} {poly.max_rel_error[kk]:11.3%} {rel_t:11.4%} "
              f"{poly.max_abs_error[kk]:9.3%} {abs_t:9.4%}")
    for kk in range(1, d + 1):
        if kk not in poly.coefs:
            print(f"  {names[kk]}: too few samples to fit ({len(samples.get(kk, ([], []))[1])})")
    from emps.outputs.files import write_json

    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, poly.to_json())
    print(f"wrote {out} (use: --set wall.density_function=polynomial --set wall.polynomial_file={out})")
    return 0



def cmd_animate(args) -> int:
    try:
        from emps.outputs.animation import command
    except ImportError as e:
        raise CaseError(f"animate: not available in this installation ({e})") from None
    return command(args)


def cmd_bench(args) -> int:
    from emps.bench import main_bench

    return main_bench(args)


def main(argv=None) -> int:
    configure()  # (before the first import of compiled code: emps/cache.py)
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return 2
    try:
        return {"run": cmd_run, "cases": cmd_cases, "validate": cmd_validate, "sweep": cmd_sweep,
                "wallfit": cmd_wallfit, "bench": cmd_bench, "animate": cmd_animate}[args.command](args)
    except CaseError as e:
        sys.stderr.write(f"emps: error: {one_line(e)}\n")
        return 2
    except KeyboardInterrupt:  # before the run's own handler was in place (or a second Ctrl-C)
        sys.stderr.write("emps: interrupted\n")
        return 130
    except MemoryError:
        sys.stderr.write("emps: error: out of memory (the estimate before the run was too low; "
                         "set limits.max_memory_gb lower or use a coarser resolution.l0)\n")
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
