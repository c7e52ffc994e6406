"""Validation against experiments and theory, and parameter sweeps.

    from emps.validation import validate
    res = validate("dambreak", out="runs/db")        # runs the case, writes validation.json, report.md
    res.metrics["front_rms_Z"]["value"]

    validate("dambreak", from_run="runs/db")         # judge a finished run, no simulation

``cases`` says what each built-in case is compared with (``VALIDATORS``), ``metrics`` holds the
error figures (plain numpy), ``sweep`` runs every combination of parameters on local processes or
a Dask cluster. Each metric in ``validation.json`` carries its definition.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from emps.case.schema import Case, CaseError, load_case, read_case_dict
from emps.outputs import runfolder as rf
from emps.outputs.files import atomic_write, write_json
from emps.validation.base import Validator
from emps.validation.cases import DamBreak, Hydrostatic, KoshizukaOka, Lobovsky
from emps.validation.rundata import RunData
from emps.validation.seawall import SeaWall
from emps.validation.spheric2 import SphericTest2
from emps.validation.wavecases import SolitaryRunup, WaveMaker

#: the validated cases: case name -> its validator (one line per case)
VALIDATORS: dict[str, Validator] = {v.name: v for v in (DamBreak(), KoshizukaOka(), Lobovsky(), Hydrostatic(),
                                                         SphericTest2(), SeaWall(), WaveMaker(), SolitaryRunup())}

__all__ = ["VALIDATORS", "ValidationResult", "validate", "validate_run", "validator_for"]


@dataclass
class ValidationResult:
    case: str
    status: str  #: the run's status (completed, unstable, interrupted)
    metrics: dict[str, dict]
    out: Path
    run_dir: Path


def validator_for(case: str | Path | Case) -> Validator:
    """The validator of a built-in case name, or of the case name inside a case file or Case."""
    names = []
    if isinstance(case, Case):
        names.append(case.case.name)
    else:
        if str(case) in VALIDATORS:
            return VALIDATORS[str(case)]
        if Path(case).exists():
            _, name = read_case_dict(case)
            names.append(name)
    for n in names:
        if n in VALIDATORS:
            return VALIDATORS[n]
    raise CaseError(f"case '{case}': no validation is defined for it (validated cases: {', '.join(VALIDATORS)})")


def validate(case: str | Path, out: str | Path | None = None, from_run: str | Path | None = None,
             overrides: list[str] | dict | None = None, progress: bool = False, report: bool = True,
             overwrite: bool = True) -> ValidationResult:
    """Run ``case`` (or read the completed run in ``from_run``) and validate it into ``out``.

    Without ``from_run``, the run's outputs go to ``out`` (default ``runs/<case>``) as with
    ``emps run`` (``overwrite=False``, as ``emps validate`` without ``--overwrite``: a folder
    that already holds a run is refused); with it, ``validation.json`` and the report go to
    ``out`` (default: the run's folder), and a run that did not complete (running, killed,
    interrupted, unstable, failed) is refused. Raises CaseError on bad input."""
    v = validator_for(case)
    if from_run is not None:
        if overrides:
            raise CaseError("--set: cannot change the parameters of a finished run (--from); run the case again")
        rd = RunData.load(from_run)
        if rd.case.case.name != v.name:
            raise CaseError(f"--from '{from_run}': that run is case '{rd.case.case.name}', not '{v.name}'")
        if rd.status != "completed":
            from emps.outputs.runfolder import describe_folder

            span = "" if rd.status == "running" else \
                f" (it stopped at t = {rd.summary.get('t_end') or 0:.4g} s of {rd.case.time.end:g} s)"
            raise CaseError(f"--from '{from_run}': it holds {describe_folder(rd.run_dir)}, which did not complete"
                            f"{span}; " + ("run it again with other parameters" if rd.status == "unstable" else
                                           f"continue it with emps run --resume {from_run}, then validate it"))
        out = Path(out) if out is not None else rd.run_dir
    else:
        from emps.outputs.runfolder import refuse_existing
        from emps.runtime.loop import announce_compile
        from emps.runtime.simulation import Simulation

        c = load_case(case, overrides)
        v.check(c)
        out = Path(out) if out is not None else Path("runs") / c.case.name
        if not overwrite:
            refuse_existing(out, f"validate it with --from {out}, or " if (out / rf.SUMMARY).exists() else "")
        announce_compile(c, progress)
        Simulation(c).run(out, progress=progress, overwrite=overwrite)
        rd = RunData.load(out)
    return validate_run(rd, v, out, report=report)


def validate_run(rd: RunData, v: Validator, out: Path, report: bool = True) -> ValidationResult:
    """Metrics of a loaded run, written to ``out/validation.json`` (and the report)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = v.metrics(rd) if len(rd.probes.get("t", [])) else {}
    doc = {
        "case": v.name, "title": v.title, "run_dir": str(rd.run_dir), "status": rd.status,
        "message": rd.summary.get("message", ""), "t_end": rd.summary.get("t_end"),
        "l0_m": rd.case.resolution.l0, "wall_time_s": rd.summary.get("wall_time_s"),
        "case_end_s": rd.case.time.end,  # (t_end below it: the metrics cover t = 0 to t_end only)
        "metrics": metrics,
    }
    write_json(out / rf.VALIDATION, doc)
    res = ValidationResult(v.name, rd.status, metrics, out, rd.run_dir)
    if report:
        write_report(rd, v, res)
    return res


def write_report(rd: RunData, v: Validator, res: ValidationResult) -> Path:
    plots = res.out / rf.PLOTS
    plots.mkdir(exist_ok=True)
    figs = v.plots(rd, plots)
    s = rd.summary
    lines = [f"# Validation: {v.title}", "",
             f"Run `{rd.run_dir}`: case `{rd.case.case.name}`, status **{s.get('status')}**"
             + (f" ({s.get('message')})" if s.get("message") else "")
             + f", t_end = {s.get('t_end', 0):.4g} s, l0 = {rd.case.resolution.l0:g} m, "
             f"{s.get('n_fluid')} fluid particles, {s.get('steps')} steps, "
             f"loop {s.get('wall_time_s', 0):.1f} s on {s.get('threads')} thread(s).", "",
             "Metrics (also in `validation.json`, with their definitions):", "",
             "| metric | value | reference | error | bound | pass |", "|---|---|---|---|---|---|"]

    def fmt(x):
        return "" if x is None else (f"{x:.4g}" if isinstance(x, float) else str(x))

    for k, m in res.metrics.items():
        unit = m["unit"] if m["unit"] != "1" else ""
        passed = "" if "pass" not in m else ("yes" if m["pass"] else "**no**")
        lines.append(f"| `{k}` | {fmt(m['value'])} {unit} | {fmt(m.get('reference'))} | "
                     f"{fmt(m.get('error'))} | {fmt(m.get('bound'))} | {passed} |")
    lines += ["", "Definitions:", ""]
    lines += [f"- `{k}`: {m['definition']}" + (f"; error is {m['error_kind']}" if "error_kind" in m else "")
              for k, m in res.metrics.items()]
    lines.append("")
    for cap, f in figs:
        lines += [f"## {cap}", "", f"![{cap}](plots/{f})", ""]
    path = res.out / rf.REPORT
    atomic_write(path, "\n".join(lines))
    return path


def read_validation(folder: str | Path) -> dict | None:
    """``validation.json`` of a folder, or None when absent or unreadable."""
    try:
        return json.loads((Path(folder) / rf.VALIDATION).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
