"""Checkpoints: the full state of a run, written atomically, restored bit for bit.

A checkpoint is ``DIR/checkpoints/step_NNNNNNNNNN.npz`` (numpy's zip of arrays, read with
``allow_pickle=False``; one member ``meta`` holds a JSON string). It holds everything the time loop
reads, so that a run resumed from it computes exactly what the uninterrupted run computes:

- the particles: position, velocity, kind (fluid/wall/dummy/out), pressure, number density;
- time, step count, the largest speed of the last step (the adaptive time step's only state);
- the stepper's state (``emps.stepper.engine``): the slot order of the particles (``ids``; the
  stepper re-sorts the fluid by cell), its second position/velocity buffer, reference positions,
  neighbour lists (padded rows, stored as they are: rebuilding them would re-sort the fluid) and
  its whole float/int state (time, step, umax, steps since the build, build counters, ...);
- the output events (next probe, VTU and picture), every probe row and forces.csv row so far, the VTU times, the
  particles that left the domain, the step-size extremes and the accumulated timings;
- the wall model's diagnostics (one-layer wall: closest approach, impermeability activations).

There is no random state (emps draws no random numbers).

Writing goes to a temporary file, is fsynced and renamed (and the folder fsynced), so a checkpoint
file is either complete or absent. ``meta`` holds a CRC-32 of every array (``crc``): a new
checkpoint is read back and its checksums checked before any older one is removed (the newest
``checkpoint.keep``, 2, are kept), and a resume checks them too. A damaged checkpoint skipped on
resume is reported and moved aside (``checkpoints/damaged_step_N.npz``), so that it never counts
as one of the last two.
"""

from __future__ import annotations

import json
import math
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emps._version import __version__
from emps.case.schema import Case, CaseError, load_case, resolved, upgrade_resolved
from emps.outputs import runfolder as rf
from emps.outputs.files import _fsync_dir

FORMAT = 1
FOLDER = rf.CHECKPOINTS
#: keys a resumed run may change: how long it goes on, how it checkpoints, its memory limit, where
#: it runs (run.device: the CPU and GPU engines hold the same state)
RESUME_MAY_CHANGE = ("time.end", "time.max_steps", "checkpoint", "limits", "run")


class CheckpointError(RuntimeError):
    """A checkpoint could not be written or does not fit the run."""


@dataclass
class LoopState:
    """The time loop's own state, beside the particles and neighbour list held by ``Simulation``."""

    counts: dict[str, int]  #: index of the next output of each kind (probe, vtu, snapshot)
    rows: list[list[float]] = field(default_factory=list)  #: probe rows so far, full precision
    force_rows: list[list[float]] = field(default_factory=list)  #: forces.csv rows so far, full precision
    pvd_times: list[float] = field(default_factory=list)  #: times of the VTU files so far
    dt_min: float = math.inf
    dt_max: float = 0.0
    loop_s: float = 0.0  #: time-loop seconds of all segments so far
    output_s: float = 0.0
    compile_s: float = 0.0
    checkpoint_s: float = 0.0
    resumed_at: list[int] = field(default_factory=list)  #: steps this run was resumed at
    out_logged: int = 0  #: entries of ``Simulation.out_log`` already written to the log files


@dataclass
class Checkpoint:
    path: Path
    meta: dict
    arrays: dict[str, np.ndarray]
    #: newer checkpoints of the folder that were skipped as damaged: (path, why)
    skipped: list[tuple[Path, str]] = field(default_factory=list)

    @property
    def steps(self) -> int:
        return int(self.meta["steps"])

    @property
    def t(self) -> float:
        return float(self.meta["t"])


def _crc(a: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8))


def checkpoint_files(folder: Path) -> list[Path]:
    """Checkpoint files of a run folder, oldest first."""
    d = Path(folder) / FOLDER
    if not d.is_dir():
        return []
    files = [f for f in d.glob("step_*.npz") if f.stem[5:].isdigit()]
    return sorted(files, key=lambda f: int(f.stem[5:]))


def clear(folder: Path) -> None:
    """Remove the checkpoints of an earlier run in this folder (a fresh run starts over)."""
    d = Path(folder) / FOLDER
    if d.is_dir():
        for f in list(d.glob("step_*.npz")) + list(d.glob(".step_*.tmp")) + list(d.glob("damaged_step_*.npz")):
            f.unlink()


def _savez(f, arrays: dict[str, np.ndarray]) -> None:
    np.savez(f, **arrays)


def save(folder: Path, sim, loop: LoopState, keep: int = 2) -> Path:
    """Write the state of ``sim`` and ``loop`` as a new checkpoint; returns its path."""
    p, eng = sim.particles, sim.engine
    d = p.dim
    log = sim.out_log
    lists = {"engine": True, "stride": int(eng.stride), "steps_since": eng.steps_since,
             "builds": eng.builds, "early_builds": eng.early_builds}
    meta = {
        "format": FORMAT, "emps_version": __version__, "parameters": resolved(sim.case),
        "t": sim.t, "steps": sim.steps, "umax": float(sim.umax),
        "n_total": p.n_total, "n_fluid": p.n_fluid, "dim": d,
        "neighbours": lists,
        "counts": loop.counts, "dt_min": loop.dt_min, "dt_max": loop.dt_max,
        "loop_s": loop.loop_s, "output_s": loop.output_s, "compile_s": loop.compile_s,
        "checkpoint_s": loop.checkpoint_s, "resumed_at": loop.resumed_at, "out_logged": loop.out_logged,
    }
    n_cols = 1 + len(sim.probes.names)
    arrays = {
        "meta": np.array(json.dumps(meta)),
        "x": p.x, "u": p.u, "kind": p.kind, "pressure": p.pressure, "number_density": p.number_density,
        "probe_rows": np.array(loop.rows, dtype=np.float64).reshape(-1, n_cols),
        "force_rows": np.array(loop.force_rows, dtype=np.float64).reshape(-1, 1 + _force_columns(sim)),
        "pvd_times": np.array(loop.pvd_times, dtype=np.float64),
        "out_particle": np.array([e["particle"] for e in log], dtype=np.int64),
        "out_step": np.array([e["step"] for e in log], dtype=np.int64),
        "out_t": np.array([e["t"] for e in log], dtype=np.float64),
        "out_position": np.array([e["position"] for e in log], dtype=np.float64).reshape(-1, d),
        # wall model diagnostics (one-layer wall: closest approach, impermeability activations)
        "wall_min": sim.wall.wall_min, "wall_contacts": sim.wall.contacts,
        # the slot order, then the stepper's state (second buffer, lists, clock, moving walls' build
        # positions and accelerations, the wall bins: ``Engine.state_arrays``)
        "ids": p.ids,
        **eng.state_arrays(),
    }
    meta["crc"] = {k: _crc(np.asarray(v)) for k, v in arrays.items() if k != "meta"}
    arrays["meta"] = np.array(json.dumps(meta))
    target = Path(folder) / FOLDER
    target.mkdir(parents=True, exist_ok=True)
    path = target / f"step_{sim.steps:010d}.npz"
    tmp = target / f".{path.name}.tmp"
    try:
        with open(tmp, "wb") as f:
            _savez(f, arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    _fsync_dir(target)
    try:  # read it back: older checkpoints are removed only once this one is known to be good
        load(path)
    except CheckpointError as e:
        try:
            path.unlink()
        except OSError:
            pass
        raise CheckpointError(f"the new checkpoint did not read back intact ({e}); the older ones are kept") from None
    for old in checkpoint_files(folder)[:-keep]:
        try:
            old.unlink()
        except OSError:
            pass
    return path


def load(path: Path) -> Checkpoint:
    """Read one checkpoint file (no pickle); CheckpointError if it is not a readable checkpoint."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
    except Exception as e:  # a damaged zip, a missing member, bad JSON: all mean "not usable"
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {meta.get('format')!r}, this emps reads {FORMAT}")
    crc = meta.get("crc")
    if crc is not None:  # (older checkpoints have none)
        bad = sorted(k for k in set(crc) | set(arrays) if k not in arrays or crc.get(k) != _crc(arrays[k]))
        if bad:
            raise CheckpointError(f"{path}: checksum mismatch in {', '.join(bad)} (damaged on disk)")
    return Checkpoint(Path(path), meta, arrays)


def read_meta(path: Path) -> dict:
    """Only the ``meta`` member of a checkpoint (time, step, parameters...), without the arrays."""
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


def scan(folder: Path) -> tuple[Checkpoint | None, list[tuple[Path, str]]]:
    """The newest readable checkpoint of a run folder (None if there is none) and the newer ones
    skipped as damaged, ``(path, why)``."""
    folder = Path(folder)
    d = folder / FOLDER
    for f in d.glob(".step_*.tmp") if d.is_dir() else []:  # left by a killed write
        f.unlink()
    skipped = []
    for f in reversed(checkpoint_files(folder)):
        try:
            ck = load(f)
        except CheckpointError as e:
            skipped.append((f, str(e)))
            continue
        ck.skipped = skipped
        return ck, skipped
    return None, skipped


def latest(folder: Path) -> Checkpoint:
    """The newest readable checkpoint of a run folder (CaseError if there is none)."""
    ck, skipped = scan(folder)
    if ck is not None:
        return ck
    why = f" ({'; '.join(e for _, e in skipped)})" if skipped else ""
    raise CaseError(f"--resume '{folder}': no usable checkpoint in {Path(folder) / FOLDER}{why}")


def set_aside(path: Path) -> Path:
    """Move a damaged checkpoint out of the way (``damaged_step_N.npz``); returns its new path."""
    path = Path(path)
    new = path.with_name("damaged_" + path.name)
    os.replace(path, new)
    return new


def _flat(d: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def resume_case(ck: Checkpoint, case=None, overrides=None) -> Case:
    """The case of a resumed run: the checkpoint's own, or ``case`` (name, path) with ``overrides``;
    CaseError if it differs from the checkpoint's in anything but ``RESUME_MAY_CHANGE``."""
    return resume_case_of(ck.meta["parameters"], case, overrides)


def resume_case_of(params: dict, case=None, overrides=None) -> Case:
    """``resume_case`` for the resolved case ``params`` of a run (its checkpoint's or summary's).
    ``params`` are read with this version's schema, so that keys added since the run was started
    take their defaults (which do not change a run) instead of counting as changed."""
    params = upgrade_resolved(params)  # (a case of an older version: renamed keys, other models' keys)
    old = load_case(params)
    new = load_case(case if case is not None else params, overrides)
    a, b = _flat(resolved(old)), _flat(resolved(new))
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key) and not any(key == k or key.startswith(k + ".") for k in RESUME_MAY_CHANGE):
            raise CaseError(f"key '{key}': differs from the run being resumed ({a.get(key)!r} there, "
                            f"{b.get(key)!r} here); only {', '.join(RESUME_MAY_CHANGE)} may change on resume")
    return new


def restore(sim, ck: Checkpoint) -> LoopState:
    """Put the state of ``ck`` into ``sim`` (built from the same case); returns the loop state."""
    m, a = ck.meta, ck.arrays
    p = sim.particles
    if m["n_total"] != p.n_total or m["n_fluid"] != p.n_fluid or m["dim"] != p.dim or a["x"].shape != p.x.shape:
        raise CaseError(f"--resume: checkpoint {ck.path} holds {m['n_total']} particles ({m['n_fluid']} fluid, "
                        f"{m['dim']}D), the case makes {p.n_total} ({p.n_fluid} fluid, {p.dim}D)")
    p.x[:] = a["x"]
    p.u[:] = a["u"]
    p.kind[:] = a["kind"]
    p.pressure[:] = a["pressure"]
    p.number_density[:] = a["number_density"]
    d = p.dim
    positions = a["out_position"].reshape(-1, d)
    sim.out_log = [{"particle": int(i), "t": float(t), "step": int(s), "position": [float(v) for v in pos]}
                   for i, t, s, pos in zip(a["out_particle"], a["out_t"], a["out_step"], positions)]
    nm = m["neighbours"]
    if not nm.get("engine"):
        raise CaseError(f"--resume: checkpoint {ck.path} was written by the reference step of an older emps, "
                        "which this version no longer has; run the case again from the start")
    _restore_engine(sim, ck)
    if "wall_min" in a and a["wall_min"].shape == sim.wall.wall_min.shape:
        sim.wall.wall_min[:] = a["wall_min"]
        sim.wall.contacts[:] = a["wall_contacts"]
    n_cols = 1 + len(sim.probes.names)
    rows = a["probe_rows"].reshape(-1, n_cols)
    force_rows = a["force_rows"].reshape(-1, 1 + _force_columns(sim)) if "force_rows" in a else np.zeros((0, 1))
    return LoopState(
        counts={k: int(v) for k, v in m["counts"].items()},
        rows=[[float(v) for v in r] for r in rows],
        force_rows=[[float(v) for v in r] for r in force_rows],
        pvd_times=[float(t) for t in a["pvd_times"]],
        dt_min=float(m["dt_min"]), dt_max=float(m["dt_max"]),
        loop_s=m["loop_s"], output_s=m["output_s"], compile_s=m["compile_s"], checkpoint_s=m["checkpoint_s"],
        resumed_at=list(m["resumed_at"]) + [sim.steps], out_logged=len(sim.out_log),
    )


def _force_columns(sim) -> int:
    """Columns of forces.csv besides the time (0 without ``output.forces``)."""
    return len(sim.forces.columns) if getattr(sim, "forces", None) is not None else 0


def _restore_engine(sim, ck: Checkpoint) -> None:
    """The fast engine's state as saved: slot order, buffers, lists and counters, bit for bit."""
    a, p = ck.arrays, sim.particles
    try:
        sim.engine.restore_state(a, int(ck.meta["neighbours"]["stride"]))
    except ValueError as e:
        raise CheckpointError(f"{ck.path}: {e}") from None
    p.ids[:] = a["ids"]


class Policy:
    """When to write a checkpoint: every ``every_steps`` steps and every ``every_seconds`` s."""

    def __init__(self, cfg, clock):
        self.every_steps = cfg.every_steps
        self.every_seconds = cfg.every_seconds
        self.keep = cfg.keep
        self.clock = clock
        self.last = clock()

    def due(self, steps: int) -> bool:
        if self.every_steps and steps % self.every_steps == 0:
            return True
        return bool(self.every_seconds) and self.clock() - self.last >= self.every_seconds

    def done(self) -> None:
        self.last = self.clock()
