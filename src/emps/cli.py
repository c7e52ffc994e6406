"""Command line: ``emps run``, ``emps cases``, ``emps wallfit``.

Exit codes: 0 success, 1 the run went unstable or failed, 2 bad input (one line on stderr naming
the key and what is wrong), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys

from .config import CaseError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        sys.stderr.write(f"emps: error: {message}\n")
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="emps", description="Explicit MPS solver for free-surface flow")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="run a case")
    r.add_argument("case", help="built-in case name or path to a .toml case file")
    r.add_argument("--out", help="output folder (default runs/<case>)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted name, e.g. --set time.end=0.5")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    sub.add_parser("cases", help="list the built-in cases")
    w = sub.add_parser("wallfit", help="fit the report's wall polynomials (eq 19, 21) to a multi-layer run")
    w.add_argument("case", help="built-in case name or path to a .toml case file")
    w.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key by its dotted name")
    w.add_argument("--time", type=float, default=None, help="simulated time to sample, s (default: min(time.end, 1))")
    w.add_argument("--every", type=int, default=10, help="steps between samples (default 10)")
    w.add_argument("--out", help="JSON file for wall.polynomial_file (default runs/<case>/wallfit.json)")
    return p


def cmd_cases(args) -> int:
    from .config import builtin_cases, read_case_dict

    for name, path in sorted(builtin_cases().items()):
        data, _ = read_case_dict(path)
        print(f"{name:14s} {data.get('case', {}).get('description', '')}")
    return 0


def cmd_run(args) -> int:
    from .config import load_case
    from .simulation import Simulation

    case = load_case(args.case, args.overrides)
    sim = Simulation(case)
    try:
        out = args.out
        if out is not None:
            from pathlib import Path

            Path(out).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CaseError(f"--out '{args.out}': cannot create the folder: {e.strerror}") from None
    res = sim.run(args.out, progress=not args.quiet)
    s = res.summary
    if res.status == "unstable":
        sys.stderr.write(f"emps: run unstable: {s['message']}\nemps: outputs kept in {res.out}\n")
        return 1
    if res.status == "interrupted":
        sys.stderr.write(f"emps: {s['message']}; outputs kept in {res.out}\n")
        return 130
    if not args.quiet:
        print(f"{s['case']}: {s['status']}, {s['steps']} steps to t = {s['t_end']:.4g} s, "
              f"{s['n_fluid']} fluid + {s['n_wall']} wall + {s['n_dummy']} dummy particles, "
              f"loop {s['wall_time_s']:.2f} s, compile {s['compile_time_s']:.2f} s, "
              f"{s['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s, {s['n_out']} out -> {res.out}")
    return 0


def cmd_wallfit(args) -> int:
    from .walls.wallfit import wallfit_command

    return wallfit_command(args)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return 2
    try:
        return {"run": cmd_run, "cases": cmd_cases, "wallfit": cmd_wallfit}[args.command](args)
    except CaseError as e:
        sys.stderr.write(f"emps: error: {e}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
