"""The pressure models of issue 15 side by side: the report's E-MPS and each new term, one at a
time and together, on the validation metrics of the built-in cases (docs/validation.md,
"Enhanced pressure").

    python benchmarks/pressure_study.py --out studies/pressure [--workers 2] [--cases lobovsky hydrostatic dambreak]
    python benchmarks/pressure_study.py --out studies/pressure --table     # the markdown table only

Each (variant, case) is one ``emps validate`` run (outputs to ``OUT/<case>/<variant>``, VTU and
pictures off except where the validator needs frames), run in a worker process with one thread;
finished runs are kept and not run again. The table gives the case's key metrics and the loop's
cost per particle-step (``summary.json``: loop seconds / (particles x steps), one thread, shared
machine: indicative).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# the report's E-MPS is every case's own setting; the variants change the pressure-related keys only
REPORT = {"density.model": "summation", "pressure.model": "hyperbolic", "surface.model": "number-density",
          "collision.model": "fixed", "shifting.model": "none"}
CONTINUITY = {"density.model": "continuity", "pressure.model": "linear", "surface.model": "none",
              "density.diffusion": 1.0}
DPC = {"collision.model": "dynamic", "collision.range": 0.8}
VARIANTS = {
    "report": REPORT,
    "+continuity": {**REPORT, **CONTINUITY},
    "+DPC": {**REPORT, **DPC},
    "+asymmetry": {**REPORT, "surface.model": "asymmetry"},
    "DPC+asymmetry": {**REPORT, **DPC, "surface.model": "asymmetry"},
    "all": {**REPORT, **CONTINUITY, **DPC, "surface.model": "asymmetry"},
    "+continuity+shifting": {**REPORT, **CONTINUITY, "shifting.model": "fickian", "shifting.coefficient": 0.05},
    "DPC+asymmetry+shifting": {**REPORT, **DPC, "surface.model": "asymmetry", "shifting.model": "fickian",
                               "shifting.coefficient": 0.01},
    "shipped": {},  # the case file as it is
}
METRICS = {
    "lobovsky": ["P1_impact_time", "P1_first_peak", "P1_first_peak_10ms", "P1_impulse", "P2_first_peak_10ms",
                 "P2_impulse", "P3_first_peak_10ms", "P3_impulse", "P4_first_peak_10ms", "P4_impulse",
                 "P1_roughness", "P1_zero_fraction", "H2_rms", "H4_rms"],
    "hydrostatic": ["p_A_mean_Pa", "p_A_std_Pa", "particles_rms"],
    "dambreak": ["front_rms_Z", "front_bias_Z"],
    "koshizuka_oka": ["front_rms_Z"],
    "dambreak3d": ["P1_impact_time", "P1_peak", "P1_peak_10ms", "H2_rms", "H4_rms"],
}
QUIET = {"output.snapshots": False, "output.animation": False}


def _one(job):
    case, variant, out, extra = job
    os.environ["NUMBA_NUM_THREADS"] = "1"
    from emps.validation import validate

    folder = Path(out) / case / variant
    if (folder / "validation.json").exists():
        return case, variant, "kept"
    over = {**QUIET, **VARIANTS[variant], **extra}
    if case != "hydrostatic":  # (the hydrostatic validator averages its profiles over VTU frames)
        over["output.vtu"] = False
    try:
        validate(case, out=folder, overrides=over)
        return case, variant, "done"
    except Exception as e:  # a variant that goes unstable is a result too
        return case, variant, f"failed: {type(e).__name__}: {str(e).splitlines()[0][:200]}"


def _value(folder: Path, key: str) -> str:
    try:
        m = json.loads((folder / "validation.json").read_text())["metrics"][key]
    except (OSError, KeyError, ValueError):
        return ""
    v, e = m.get("value"), m.get("error")
    if v is None:
        return ""
    s = f"{v:.3g}"
    if e is not None and m.get("reference") is not None and not key.endswith(("_rms", "_bias", "_rms_Z", "_bias_Z")):
        s += f" ({100 * e:+.1f} %)" if "time" not in key else f" ({e:+.3f})"
    return s


def _cost(folder: Path) -> str:
    """Loop microseconds per particle-step (fluid, wall and dummy particles)."""
    try:
        s = json.loads((folder / "summary.json").read_text())
        return f"{1e6 / s['particle_steps_per_s']:.2f}"
    except (OSError, KeyError, ValueError, TypeError, ZeroDivisionError):
        return ""


def table(out: Path, cases) -> str:
    lines = []
    for case in cases:
        keys = METRICS[case]
        lines.append(f"**{case}**\n")
        lines.append("| variant | " + " | ".join(f"`{k}`" for k in keys) + " | us per particle-step |")
        lines.append("|---" * (len(keys) + 2) + "|")
        for v in VARIANTS:
            f = out / case / v
            if not f.exists():
                continue
            lines.append(f"| {v} | " + " | ".join(_value(f, k) for k in keys) + f" | {_cost(f)} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--cases", nargs="+", default=["lobovsky", "hydrostatic", "dambreak"], choices=list(METRICS))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for every run (e.g. time.end=0.7)")
    ap.add_argument("--table", action="store_true", help="print the table of the finished runs only")
    ap.add_argument("--figures", type=Path, help="write overlay plots of the report's and the shipped-like variants "
                    "of each case into this folder (CASE_*.png)")
    a = ap.parse_args(argv)
    if not a.table:
        extra = dict(s.split("=", 1) for s in a.set)
        extra = {k: json.loads(v) if v not in ("true", "false") else v == "true" for k, v in extra.items()}
        jobs = [(c, v, str(a.out), extra) for c in a.cases for v in a.variants]
        with ProcessPoolExecutor(a.workers) as ex:
            for case, variant, status in ex.map(_one, jobs):
                print(f"{case} {variant}: {status}", flush=True)
    print(table(a.out, a.cases))
    if a.figures:
        figures(a.out, a.cases, a.figures)
    return 0


SHIPPED_LIKE = {"lobovsky": "+DPC", "dambreak": "+DPC", "hydrostatic": "+continuity+shifting"}


def figures(out: Path, cases, folder: Path) -> None:
    """The validators' overlays of the report's models against the shipped ones, per case."""
    import shutil
    import tempfile

    from emps.validation import validator_for
    from emps.validation.rundata import RunData

    folder.mkdir(parents=True, exist_ok=True)
    for case in cases:
        v = SHIPPED_LIKE.get(case)
        if v is None or not (out / case / v).exists() or not (out / case / "report").exists():
            continue
        runs = [("report's E-MPS", RunData.load(out / case / "report")),
                (f"shipped ({v})", RunData.load(out / case / v))]
        with tempfile.TemporaryDirectory() as tmp:
            for _, name in validator_for(case).overlay(runs, Path(tmp)):
                shutil.copy(Path(tmp) / name, folder / f"{case}_{name}")
                print(folder / f"{case}_{name}")


if __name__ == "__main__":
    sys.exit(main())
