"""Parameter sweeps: every combination of the given values, each variant in its own run folder.

    emps sweep dambreak --param pressure.delta=0.15,0.25,0.35 --out sweeps/delta
    emps sweep dambreak --param resolution.l0=0.012,0.006 --scheduler tcp://127.0.0.1:8786

Variants run in local worker processes (``concurrent.futures``, spawned; no Dask needed) or, with
a scheduler address, as tasks on a Dask distributed cluster; on a cluster the workers must see
``--out`` at the same path (a shared file system) and have emps installed. Dask is an optional
extra (``pip install -e ".[dask]"``), imported only when a scheduler is given; without it,
``--scheduler`` is refused with a one-line CaseError that says how to install it. Each variant runs single-threaded
(``NUMBA_NUM_THREADS=1`` for local workers, ``numba.set_num_threads(1)`` in every task) so that
concurrent variants do not oversubscribe the cores.

A variant whose folder holds a completed run of exactly the same resolved parameters is not run
again (``resumed`` = true in ``sweep.csv``; its metrics are recomputed from the run's files), so an
interrupted sweep picks up where it stopped.
``sweep.csv`` is rewritten whole after every variant: one row per variant, the parameters,
``status``, ``resumed``, ``wall_time_s`` (the variant's wall-clock time in its worker: set-up,
compilation or cache load, the run with its outputs, the validation), ``run_dir``, ``message``, then the value of
every validation metric (and ``<metric>_error`` where it has a reference).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import itertools
import json
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from emps.case.schema import CaseError, load_case, parse_value, read_case_dict, resolved
from emps.outputs import runfolder as rf
from emps.outputs.files import atomic_write, write_json

#: s to wait for a Dask scheduler before giving up
CONNECT_TIMEOUT_S = 15.0
#: per-variant record in its run folder: the variant's wall time (set-up, run, outputs, validation)
VARIANT_FILE = "variant.json"


@dataclass
class Variant:
    index: int
    params: dict  #: dotted key -> value
    name: str  #: folder name under the sweep folder

    @property
    def overrides(self) -> dict:
        return dict(self.params)


@dataclass
class SweepResult:
    rows: list[dict]
    csv: Path
    plots: list[str] = field(default_factory=list)

    @property
    def ran(self) -> list[str]:
        return [r["run_dir"] for r in self.rows if not r["resumed"]]

    @property
    def ok(self) -> bool:
        return all(r["status"] == "completed" for r in self.rows)


def _split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets and quotes (a value may be a list)."""
    out, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_params(specs: list[str]) -> list[tuple[str, list]]:
    """``["a.b=1,2", "c=x,y"]`` -> ``[("a.b", [1, 2]), ("c", ["x", "y"])]``; CaseError on bad input."""
    if not specs:
        raise CaseError("--param: at least one --param KEY=V1,V2,... is needed")
    out, seen = [], set()
    for spec in specs:
        if "=" not in spec:
            raise CaseError(f"--param '{spec}': expected KEY=V1,V2,...")
        key, vals = (s.strip() for s in spec.split("=", 1))
        if not key or not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
            raise CaseError(f"--param '{spec}': '{key}' is not a dotted key")
        if key in seen:
            raise CaseError(f"--param '{spec}': key '{key}' is given twice")
        seen.add(key)
        parts = _split_values(vals)
        if not vals or any(p == "" for p in parts):
            raise CaseError(f"--param '{spec}': empty value (expected KEY=V1,V2,...)")
        values = [parse_value(p) for p in parts]
        if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
            raise CaseError(f"--param '{spec}': a value is repeated")
        out.append((key, values))
    return out


def _fmt_value(v) -> str:
    s = json.dumps(v) if not isinstance(v, str) else v
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", s).strip("_") or "_"


def make_variants(params: list[tuple[str, list]]) -> list[Variant]:
    keys = [k for k, _ in params]
    out, names = [], set()
    for i, combo in enumerate(itertools.product(*[v for _, v in params])):
        p = dict(zip(keys, combo))
        name = "__".join(f"{k}={_fmt_value(v)}" for k, v in p.items())
        if name in names or len(name) > 200:
            name = f"variant{i:04d}"
        names.add(name)
        out.append(Variant(i, p, name))
    return out


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=float))


def _completed(run_dir: Path, expected: dict) -> dict | None:
    """The summary of a completed run in ``run_dir`` with exactly the ``expected`` parameters."""
    try:
        s = json.loads((run_dir / rf.SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if s.get("status") != "completed" or _jsonable(s.get("parameters")) != expected:
        return None
    return s


def flat_metrics(metrics: dict) -> dict:
    row = {}
    for k, m in metrics.items():
        row[k] = m.get("value")
        if "error" in m:
            row[f"{k}_error"] = m["error"]
    return row


def run_variant(case_data: dict, overrides: dict, run_dir: str, validator: str | None) -> dict:
    """Run one variant into ``run_dir`` and validate it; a worker's task (local or Dask).

    Returns ``{"status", "message", "wall_time_s", "metrics"}``; never raises for a failed run."""
    import numba

    numba.set_num_threads(1)
    from emps.runtime.simulation import Simulation
    from emps.validation import VALIDATORS, validate_run
    from emps.validation.rundata import RunData

    out = Path(run_dir)
    t0 = time.perf_counter()
    try:
        case = load_case(case_data, overrides)
        out.mkdir(parents=True, exist_ok=True)
        res = Simulation(case).run(out, progress=False)
        row = {"status": res.status, "message": res.summary.get("message", ""), "metrics": {}}
        if validator is not None:
            v = validate_run(RunData.load(out), VALIDATORS[validator], out, report=False)
            row["metrics"] = v.metrics
        row["wall_time_s"] = time.perf_counter() - t0
        write_json(out / VARIANT_FILE, {"wall_time_s": row["wall_time_s"], "status": row["status"],
                                        "threads": res.summary.get("threads"), "overrides": overrides})
        return row
    except Exception as e:  # a worker reports, the sweep goes on
        return {"status": "failed", "message": f"{type(e).__name__}: {e}", "wall_time_s": time.perf_counter() - t0,
                "metrics": {}}


@contextlib.contextmanager
def _env(**kv):
    old = {k: os.environ.get(k) for k in kv}
    os.environ.update(kv)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def sweep(case: str | Path, params: list[str] | list[tuple[str, list]], overrides: list[str] | None = None,
          out: str | Path | None = None, workers: int | None = None, scheduler: str | None = None,
          progress: bool = True, plots: bool = True) -> SweepResult:
    """Run every combination of ``params`` (``["key=v1,v2", ...]`` or parsed pairs) of ``case``
    with the common ``overrides``; see the module docstring. Raises CaseError on bad input before
    anything runs."""
    from emps.validation import VALIDATORS, validate_run
    from emps.validation.rundata import RunData

    pairs = parse_params(params) if params and isinstance(params[0], str) else list(params)
    if not pairs:
        raise CaseError("--param: at least one --param KEY=V1,V2,... is needed")
    if workers is not None and workers < 1:
        raise CaseError(f"--workers {workers}: needs at least 1")
    base, name = read_case_dict(case)
    base = copy.deepcopy(base)
    base.setdefault("case", {})
    if not isinstance(base["case"], dict):
        raise CaseError("key 'case': is a value, not a section")
    base["case"].setdefault("name", name)
    common = load_case(base, overrides)  # validates --set
    base = resolved(common)
    variants = make_variants(pairs)
    expected = {}
    for v in variants:  # every variant must be a valid case before any runs
        try:
            expected[v.name] = _jsonable(resolved(load_case(base, v.overrides)))
        except CaseError as e:
            raise CaseError(f"--param variant {_describe(v)}: {e}") from None
    cname = common.case.name
    validator = cname if cname in VALIDATORS else None
    root = Path(out) if out is not None else Path("sweeps") / cname
    client = _connect(scheduler) if scheduler else None  # a bad address fails before anything is written
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        if client is not None:
            client.close()
        raise CaseError(f"--out '{root}': cannot create the folder: {e.strerror}") from None

    rows: dict[str, dict] = {}
    pending = []
    for v in variants:
        rd = root / v.name
        s = _completed(rd, expected[v.name])
        if s is None:
            pending.append(v)
            continue
        # metrics are recomputed from the run (cheap), so that they follow the current definitions
        val = {"metrics": validate_run(RunData.load(rd), VALIDATORS[validator], rd, report=False).metrics} \
            if validator is not None else None
        try:
            wall = json.loads((rd / VARIANT_FILE).read_text(encoding="utf-8"))["wall_time_s"]
        except (OSError, ValueError, KeyError):
            wall = None
        rows[v.name] = _row(v, {"status": "completed", "message": s.get("message", ""),
                                "wall_time_s": wall, "metrics": (val or {}).get("metrics", {})},
                            rd, resumed=True)
    csv_path = root / "sweep.csv"
    _write_csv(csv_path, variants, rows, pairs)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(variants), initial=len(variants) - len(pending), unit="variant", desc=f"sweep {cname}",
                   file=sys.stderr)

    def done(v, result):
        rows[v.name] = _row(v, result, root / v.name, resumed=False)
        _write_csv(csv_path, variants, rows, pairs)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{v.name}: {result['status']}")

    try:
        if pending:
            if client is not None:
                _run_dask(client, base, pending, root, validator, done)
            else:
                _run_local(base, pending, root, validator, done, workers)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    res = SweepResult([rows[v.name] for v in variants if v.name in rows], csv_path)
    if plots and validator is not None:
        res.plots = sweep_plots(root, variants, rows, pairs, VALIDATORS[validator])
    return res


def _describe(v: Variant) -> str:
    return ", ".join(f"{k}={json.dumps(x) if not isinstance(x, str) else x}" for k, x in v.params.items())


def _row(v: Variant, result: dict, run_dir: Path, resumed: bool) -> dict:
    row = {"variant": v.name, **{k: x for k, x in v.params.items()}, "status": result["status"], "resumed": resumed,
           "wall_time_s": result.get("wall_time_s"), "run_dir": str(run_dir), "message": result.get("message", "")}
    row.update(flat_metrics(result.get("metrics") or {}))
    return row


def _write_csv(path: Path, variants: list[Variant], rows: dict, pairs) -> None:
    fixed = ["variant"] + [k for k, _ in pairs] + ["status", "resumed", "wall_time_s", "run_dir", "message"]
    extra: list[str] = []
    for v in variants:
        for k in rows.get(v.name, {}):
            if k not in fixed and k not in extra:
                extra.append(k)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(fixed + extra)
    for v in variants:
        if v.name not in rows:
            continue
        r = rows[v.name]
        w.writerow([_cell(r.get(k)) for k in fixed + extra])
    atomic_write(path, buf.getvalue())


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return f"{x:.10g}"
    if isinstance(x, (list, dict)):
        return json.dumps(x)
    return str(x)


def read_sweep_csv(path: str | Path) -> list[dict]:
    """Rows of a ``sweep.csv`` as dicts of strings."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _run_local(base, pending, root, validator, done, workers):
    import concurrent.futures as cf
    import multiprocessing as mp

    n = min(workers or os.cpu_count() or 1, len(pending))
    # spawned children read NUMBA_NUM_THREADS when they import numba; they start during submit()
    with _env(NUMBA_NUM_THREADS="1"):
        ex = cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"))
        futs = {ex.submit(run_variant, base, v.overrides, str(root / v.name), validator): v for v in pending}
    try:
        for f in cf.as_completed(futs):
            v = futs[f]
            try:
                r = f.result()
            except Exception as e:  # the worker process died
                r = {"status": "failed", "message": f"{type(e).__name__}: {e}", "wall_time_s": None, "metrics": {}}
            done(v, r)
    except KeyboardInterrupt:
        for f in futs:
            f.cancel()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _connect(address):
    try:
        from distributed import Client
    except ImportError:
        raise CaseError("--scheduler: Dask is not installed; install the optional extra with "
                        "pip install -e \".[dask]\" (or pip install \"emps[dask]\"), or run on local processes "
                        "with --workers N") from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        raise CaseError(f"--scheduler '{address}': cannot connect: {e}") from None


def _run_dask(client, base, pending, root, validator, done):
    from distributed import as_completed

    futs = {client.submit(run_variant, base, v.overrides, str((root / v.name).resolve()), validator, pure=False,
                          key=f"emps-sweep-{v.name}-{time.time_ns()}"): v for v in pending}
    for f in as_completed(list(futs)):
        v = futs[f]
        try:
            r = f.result()
        except Exception as e:
            r = {"status": "failed", "message": f"{type(e).__name__}: {e}", "wall_time_s": None, "metrics": {}}
        done(v, r)


# -- plots across variants ----------------------------------------------------------------------
def sweep_plots(root: Path, variants, rows, pairs, validator) -> list[str]:
    """Overlay of every completed variant (the validator's plots) and, for a single numeric
    parameter, the key metrics against it. Files in ``root/plots``; returns their names."""
    from emps.validation.rundata import RunData

    folder = root / "plots"
    folder.mkdir(exist_ok=True)
    runs = []
    for v in variants:
        r = rows.get(v.name)
        if r is None or r["status"] not in ("completed", "unstable"):
            continue
        try:
            runs.append((_describe(v), RunData.load(root / v.name)))
        except CaseError:
            continue
    names = []
    if runs:
        names += [f for _, f in validator.overlay(runs, folder)]
    if len(pairs) == 1 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pairs[0][1]):
        key = pairs[0][0]
        from emps.validation.base import _plt, _save

        plt = _plt()
        ok = [rows[v.name] for v in variants if v.name in rows and rows[v.name]["status"] == "completed"]
        mets = [m for m in validator.key_metrics if any(r.get(m) is not None for r in ok)]
        if ok and mets:
            from emps.validation import read_validation

            refs = (read_validation(ok[0]["run_dir"]) or {}).get("metrics", {})
            fig, axes = plt.subplots(1, len(mets), figsize=(4.2 * len(mets), 3.6), dpi=110, squeeze=False)
            for ax, m in zip(axes[0], mets):
                xs = [r[key] for r in ok if r.get(m) is not None]
                ys = [r[m] for r in ok if r.get(m) is not None]
                ax.plot(xs, ys, "o-", label="simulation")
                if refs.get(m, {}).get("reference") is not None:
                    ax.axhline(refs[m]["reference"], color="k", ls="--", lw=1, label="reference")
                    ax.legend(fontsize=8)
                ax.set_xlabel(key)
                ax.set_ylabel(m)
                ax.grid(alpha=0.3)
                if all(x > 0 for x in xs) and max(xs) / min(xs) >= 10:
                    ax.set_xscale("log")
            fname = f"metrics_vs_{key}.png"
            _save(fig, folder / fname)
            names.append(fname)
    return [str(folder / n) for n in names]
