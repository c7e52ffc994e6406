"""The time loop of a run, with its outputs, checkpoints and ways to end.

``Simulation.run`` hands over to ``RunLoop``: it compiles the kernels, starts the run (or restores
it from a checkpoint), steps to ``time.end`` (or ``time.max_steps``), writes the outputs as their
times come and a checkpoint by the case's ``[checkpoint]`` policy, and ends in one of four ways,
always with a last checkpoint and ``summary.json``:

- ``completed``: the end time (or step count) was reached;
- ``unstable``: NaN, a runaway speed or too many particles out (``Simulation.check``); the last
  probe row, VTU and picture are written first, so the state that blew up can be looked at;
- ``interrupted``: SIGINT or SIGTERM (``interrupt.StopRequest``); the step in progress is finished;
- ``failed``: an output could not be written (a full disk); nothing half-written is left (every
  file is atomic or cut back to its last whole row) and a failed output is written again on resume.

Outputs are events at multiples of their interval; ``counts[kind]`` is the index of the next one,
advanced right after each output is written, so an output that failed is still due when the run
is resumed and is written then, from the same state.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numba
import numpy as np

from emps._version import __version__
from emps.case.schema import resolved
from emps.errors import one_line
from emps.outputs import runfolder as rf
from emps.outputs.files import CsvWriter, LineWriter, write_json
from emps.outputs.runfolder import clear_run_folder
from emps.outputs.snapshots import SnapshotWriter
from emps.outputs.vtu import PvdWriter
from emps.particles import OUT
from emps.runtime import checkpoint
from emps.runtime.interrupt import StopRequest
from emps.runtime.results import RunResult, RunUnstable


@contextlib.contextmanager
def interruptible():
    """Ctrl-C stops what runs inside at once, as a KeyboardInterrupt, even where numba's compiler
    would turn it into another error (a signal landing in one of its ctypes callbacks is
    "ignored" there, and the compile then fails with a RuntimeError or goes on)."""
    seen = []
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, handler)
    hook = sys.unraisablehook
    sys.unraisablehook = lambda u: None if seen else hook(u)
    try:
        yield
    except Exception:
        if seen:
            raise KeyboardInterrupt from None
        raise
    finally:
        signal.signal(signal.SIGINT, old)
        sys.unraisablehook = hook
    if seen:  # swallowed on the way: stop now
        raise KeyboardInterrupt


#: kinds of case (dimension, wall model) whose compile was announced: kind -> when
_ANNOUNCED: dict[tuple[int, str], float] = {}


def _compile_note(case) -> None:
    if case.run.device == "cuda":
        print(f"compiling the {case.case.dim}D CUDA kernels (at the start of every GPU run: about half a minute) ...",
              file=sys.stderr, flush=True)
        return
    print(f"compiling the {case.case.dim}D kernels for the {case.wall.model} wall (once: about half a minute on "
          "2 cores; cached for later runs) ...", file=sys.stderr, flush=True)


def announce_compile(case, progress: bool = True) -> None:
    """Say at once that the kernels of ``case`` will be compiled, when numba's cache holds none of
    its kind: call it before ``Simulation(case)``, whose set-up already compiles small kernels on
    a cold cache (the run loop then does not say it again)."""
    if not progress:
        return
    from emps.stepper.engine import cache_is_cold
    from emps.walls import WALL_MODELS

    kind = (case.case.dim, case.wall.model)
    if kind not in _ANNOUNCED and cache_is_cold(case.case.dim, WALL_MODELS[case.wall.model].code):
        _ANNOUNCED[kind] = time.perf_counter()
        _compile_note(case)


def _relative(path, folder: Path) -> str | None:
    if path is None:
        return None
    try:
        return str(Path(path).relative_to(folder))
    except ValueError:
        return str(path)


class OutputFailed(RuntimeError):
    """An output file could not be written (a full disk, say); the message names the file."""


def _guarded(what: str, fn, *args):
    try:
        return fn(*args)
    except OSError as e:
        raise OutputFailed(f"writing {what} failed: {e.strerror or e}") from e


class RunLoop:
    def __init__(self, sim, out: Path, progress: bool, resume=None):
        """The loop of ``sim`` writing ``out``; ``resume`` (``simulation.ResumePoint``) continues
        a run from its checkpoint."""
        self.sim = sim
        self.resume = resume
        self.out = Path(out)
        self.progress = progress
        case = sim.case
        oc = case.output
        self.events = {"probe": oc.probe_interval}
        if oc.vtu:
            self.events["vtu"] = oc.vtu_interval
        if oc.snapshots:
            self.events["snapshot"] = oc.snapshot_interval
        self.t_end, self.max_steps = case.time.end, case.time.max_steps
        p = sim.particles
        fluid_top = p.x[: p.n_fluid, -1].max() + 0.5 * sim.l0 if p.n_fluid else sim.l0
        self.pmax = case.fluid.density * float(np.linalg.norm(sim.params.g)) * fluid_top
        self.writers: list = []
        self.snaps = SnapshotWriter(sim.l0, self.pmax, case.case.name,  # one figure for all pictures
                                    [(b.min, b.max) for b in case.geometry.obstacles])
        self.pvd = None
        self.run_log = None
        self.stop = StopRequest()
        self.loop: checkpoint.LoopState | None = None
        self.policy = checkpoint.Policy(case.checkpoint, time.monotonic)
        self._seg = None  #: (start, output_s, checkpoint_s) of this segment's time loop

    # -- starting ---------------------------------------------------------------------------
    def _compile(self) -> float:
        """Compile (or load from numba's cache) the kernels of this case; returns seconds. Runs
        before the run's signal handler is installed, so that Ctrl-C stops a compile at once. A
        compile that takes more than a second says what it is doing (once per case kind: the
        kernels are cached for later runs)."""
        sim = self.sim
        kind = (sim.case.case.dim, sim.case.wall.model)
        t0 = time.perf_counter()
        said = [_ANNOUNCED.pop(kind)] if kind in _ANNOUNCED else []

        def note():
            said.append(t0)
            _compile_note(sim.case)

        timer = threading.Timer(0.0 if sim.engine.cache_is_cold() else 1.0, note)
        if self.progress and not said:
            timer.daemon = True
            timer.start()
        try:
            with interruptible():
                seconds = sim.compile()
        finally:
            timer.cancel()
        if said:
            print(f"compiled in {time.perf_counter() - said[0]:.0f} s", file=sys.stderr, flush=True)
        return seconds

    def _start(self, resume, compile_s: float) -> None:
        sim, p, out = self.sim, self.sim.particles, self.out
        if resume is None:  # a fresh run (or one started again): what an older run left goes
            clear_run_folder(out)
            p.number_density[: p.n_fluid] = sim._initial_density()
            self.loop = checkpoint.LoopState(counts={k: 0 for k in self.events})
        else:
            self.loop = checkpoint.restore(sim, resume)
            for f, _ in resume.skipped:  # damaged: out of the way, never one of the last two
                try:
                    checkpoint.set_aside(f)
                except OSError:
                    pass
        self.loop.compile_s += compile_s

    def _open_outputs(self, resume) -> None:
        """Start the output files, or rewrite them to what the checkpoint knows (a resumed run)."""
        sim, p, out, loop = self.sim, self.sim.particles, self.out, self.loop
        axes = ["x", "y", "z"][: p.dim]
        # before the first step: the folder says what it holds (the resolved case, status running)
        _guarded(rf.SUMMARY, write_json, out / rf.SUMMARY, {
            "case": sim.case.case.name, "dim": sim.case.case.dim, "status": "running",
            "message": f"running since {time.strftime('%Y-%m-%dT%H:%M:%S')} (pid {os.getpid()}); a run killed "
                       "since leaves this status: emps run --resume continues it",
            "pid": os.getpid(), "n_fluid": p.n_fluid, "n_wall": p.n_wall, "n_dummy": p.n_dummy,
            "steps": sim.steps, "t_end": sim.t, "resumed_at_steps": loop.resumed_at,
            "emps_version": __version__, "parameters": resolved(sim.case)})
        self.run_log = _guarded(rf.RUN_LOG, LineWriter, out / rf.RUN_LOG, "", resume is not None)
        self.writers.append(self.run_log)
        self.probe_csv = _guarded(rf.PROBES, CsvWriter, out / rf.PROBES, ["t"] + sim.probes.names, loop.rows)
        self.writers.append(self.probe_csv)
        self.force_csv = None
        if sim.forces is not None:  # (written as probes.csv is, at the same times: outputs.forces)
            self.force_csv = _guarded(rf.FORCES, CsvWriter, out / rf.FORCES, ["t"] + sim.forces.columns,
                                      loop.force_rows)
            self.writers.append(self.force_csv)
        rows = [[e["step"], e["t"], e["particle"]] + e["position"] for e in sim.out_log]
        self.out_csv = _guarded(rf.PARTICLES_OUT, CsvWriter, out / rf.PARTICLES_OUT,
                                ["step", "t", "particle"] + axes, rows)
        self.writers.append(self.out_csv)
        if "vtu" in self.events:
            self.pvd = _guarded(rf.PVD, PvdWriter, out)
            _guarded(rf.PVD, self.pvd.restore, loop.pvd_times)
        snaps = out / rf.SNAPSHOTS
        if "snapshot" in self.events:
            _guarded("snapshots/", snaps.mkdir, 0o777, False, True)
        for f in snaps.glob("snapshot_*.png") if snaps.is_dir() else []:  # after the checkpoint, or older runs
            if not f.stem[9:].isdigit() or int(f.stem[9:]) >= loop.counts.get("snapshot", 0):
                f.unlink()
        for note in (self.resume.notes if self.resume is not None else []):
            self.log(note)
        self.log(f"resumed from {resume.path.name}" if resume is not None else
                 f"started: {p.n_fluid} fluid, {p.n_wall} wall, {p.n_dummy} dummy particles")

    # -- outputs ----------------------------------------------------------------------------
    def log(self, msg: str, step: int | None = None, t: float | None = None) -> None:
        """One line of run.log, at the current step and time or at those given (an event's)."""
        sim = self.sim
        step, t = (sim.steps if step is None else step), (sim.t if t is None else t)
        _guarded(rf.RUN_LOG, self.run_log.line, f"{time.strftime('%Y-%m-%dT%H:%M:%S')} step {step} t={t:.9g}: {msg}")

    def due(self) -> list[str]:
        t, c = self.sim.t, self.loop.counts
        return [k for k, iv in self.events.items() if t >= c[k] * iv * (1 - 1e-12)]

    def emit(self, kinds, advance: bool = True) -> None:
        sim, p, loop = self.sim, self.sim.particles, self.loop
        t0 = time.perf_counter()
        try:
            for k in kinds:
                if k == "probe":
                    row = [sim.t] + sim.probes.sample(p)
                    frow = [sim.t] + sim.sample_forces() if self.force_csv is not None else None
                    _guarded(rf.PROBES, self.probe_csv.row, row)
                    loop.rows.append(row)
                    if frow is not None:
                        try:
                            _guarded(rf.FORCES, self.force_csv.row, frow)
                        except OutputFailed:  # the probe row is due again with it (resume rewrites probes.csv)
                            loop.rows.pop()
                            raise
                        loop.force_rows.append(frow)
                elif k == "vtu":
                    act = p.slots_in_input_order()  # files list particles in their original order
                    act = act[p.kind[act] != OUT]
                    _guarded(f"vtu/particles_{len(self.pvd.entries):05d}.vtu", self.pvd.write, sim.t, p.x[act],
                             {"velocity": p.u[act], "pressure": p.pressure[act],
                              "number_density": p.number_density[act], "kind": p.kind[act],
                              "id": p.ids[act].astype(np.int64)})
                    loop.pvd_times.append(sim.t)
                elif k == "snapshot":
                    name = f"snapshots/snapshot_{loop.counts['snapshot']:04d}.png"
                    _guarded(name, self.snaps.write, self.out / name, p.in_input_order(), sim.t)
                if advance:
                    loop.counts[k] = int(math.floor(sim.t / self.events[k] * (1 + 1e-12))) + 1
        finally:
            loop.output_s += time.perf_counter() - t0

    def log_out(self) -> None:
        """Particles that left the domain since the last call: to particles_out.csv and run.log."""
        sim, loop = self.sim, self.loop
        for e in sim.out_log[loop.out_logged:]:
            _guarded(rf.PARTICLES_OUT, self.out_csv.row, [e["step"], e["t"], e["particle"]] + e["position"])
            self.log(f"fluid particle {e['particle']} left the domain at t = {e['t']:.6g} s, "
                     f"({', '.join(f'{v:.4g}' for v in e['position'])}) m", step=e["step"], t=e["t"])
            loop.out_logged += 1

    def _loop_seconds(self) -> float:
        """Time-loop seconds of all segments up to now (outputs and checkpoints left out)."""
        lp = self.loop
        if self._seg is None:
            return lp.loop_s
        t0, out0, ck0 = self._seg
        return lp.loop_s + time.perf_counter() - t0 - (lp.output_s - out0) - (lp.checkpoint_s - ck0)

    def save_checkpoint(self) -> Path:
        t0 = time.perf_counter()
        lp = self.loop
        base = lp.loop_s
        lp.loop_s = self._loop_seconds()  # the checkpoint holds the loop time so far (summed on resume)
        try:
            path = _guarded("a checkpoint", checkpoint.save, self.out, self.sim, lp, self.sim.case.checkpoint.keep)
        except checkpoint.CheckpointError as e:
            raise OutputFailed(f"writing a checkpoint failed: {e}") from e
        finally:
            lp.loop_s = base
            lp.checkpoint_s += time.perf_counter() - t0
        self.policy.done()
        return path

    # -- the loop ---------------------------------------------------------------------------
    def _running(self) -> bool:
        sim = self.sim
        return sim.t < self.t_end * (1 - 1e-12) and not (self.max_steps and sim.steps >= self.max_steps)

    def _after_advance(self, bar, steps0, c0) -> None:
        """After a step (or an engine call): the outputs that are due, the progress bar, a
        checkpoint when the policy asks for one."""
        sim = self.sim
        ready = self.due()
        if ready:
            self.emit(ready)
            if bar is not None:
                bar.update(sim.t - self._t_bar)
                self._t_bar = sim.t
                bar.set_postfix_str(f"{(sim.steps - steps0) / max(time.perf_counter() - c0, 1e-9):.0f} steps/s")
        if self.policy.due(sim.steps):
            self.save_checkpoint()

    def _time_loop(self, bar) -> None:
        """The outputs at t = 0 (or those a failed write left pending), then many steps per
        compiled call, up to the next output time (the step that reaches it is shortened to land
        on it), the next checkpoint step or ``time.max_steps``; the engine takes out particles
        that leave the domain itself (logged by ``Simulation.advance_engine``)."""
        sim, loop, events = self.sim, self.loop, self.events
        self.emit(self.due())
        steps0, c0 = sim.steps, time.perf_counter()
        self._t_bar = sim.t  # simulated time the progress bar has shown
        every = self.policy.every_steps
        while self._running() and self.stop.signum is None:
            nxt = min([loop.counts[k] * events[k] for k in events] + [self.t_end])
            n = 2**62
            if every:
                n = every - sim.steps % every
            if self.max_steps:
                n = min(n, self.max_steps - sim.steps)
            try:
                sim.advance_engine(nxt, max_steps=n, stop=self.stop)
                sim.check()
            finally:
                if sim.steps:  # (dt_min: without the steps shortened to land on an output time)
                    loop.dt_min, loop.dt_max = sim.dt_min, max(loop.dt_max, sim.engine.dt_max)
                self.log_out()
            self._after_advance(bar, steps0, c0)

    def run(self) -> RunResult:
        sim, case, out = self.sim, self.sim.case, self.out
        resume = self.resume.checkpoint if self.resume is not None else None
        status, message, notes = "completed", "", []
        bar = None
        started = False
        compile_s = self._compile()  # (a KeyboardInterrupt here ends the run before anything is written)
        self.stop.__enter__()
        try:
            self._start(resume, compile_s)
            self._seg = (time.perf_counter(), self.loop.output_s, self.loop.checkpoint_s)
            started = True
            if self.progress and sys.stderr.isatty():
                from tqdm import tqdm

                bar = tqdm(total=round(self.t_end, 9), initial=round(sim.t, 9), unit="s", desc=case.case.name,
                           file=sys.stderr, bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.3f}/{total:.3f} s "
                           "[{elapsed}<{remaining}{postfix}]")
            try:
                self._open_outputs(resume)
                self._time_loop(bar)
            except RunUnstable as e:
                status, message = "unstable", str(e)
                try:
                    self.emit([k for k in ("probe", "vtu", "snapshot") if k in self.events], advance=False)
                except Exception as e2:  # a state that blew up may not be drawable: say so, keep going
                    notes.append(str(e2) if isinstance(e2, OutputFailed) else
                                 f"the last outputs could not be made: {type(e2).__name__}: {e2}")
            except OutputFailed as e:
                status, message = "failed", str(e)
            if status == "completed" and self.stop.signum is not None and self._running():
                status = "interrupted"
                message = f"interrupted by {self.stop.name} at step {sim.steps} (t = {sim.t:.5g} s)"
            if status == "completed":
                if not self._running() and sim.t < self.t_end * (1 - 1e-12):
                    message = f"stopped at time.max_steps = {self.max_steps} (t = {sim.t:.5g} s)"
                elif self.pvd is not None and self.pvd.entries and self.pvd.entries[-1][0] < sim.t - 1e-12:
                    try:  # the final state, when the end is not a VTU time
                        self.emit(["vtu"], advance=False)
                    except OutputFailed as e:
                        status, message = "failed", str(e)
            try:
                self.save_checkpoint()
            except OutputFailed as e:
                notes.append(str(e))
        except KeyboardInterrupt:  # a second signal: stop now, without a new checkpoint
            status, message = "interrupted", f"interrupted at step {sim.steps} (t = {sim.t:.5g} s)"
        finally:
            self.stop.__exit__(None, None, None)
            if started:
                self.loop.loop_s = self._loop_seconds()
                self._seg = None
            if bar is not None:
                bar.close()
        if not started:  # interrupted while compiling or restoring: nothing to report
            raise KeyboardInterrupt
        self.animation, anim_note = self._animate(status)
        message = "; ".join([m for m in [message] + notes if m])
        files = checkpoint.checkpoint_files(out)
        if status == "unstable" and files and int(files[-1].stem[5:]) == sim.steps:
            message += f"; the state at this step is in {files[-1]}"
        elif (status != "completed" or notes) and files:
            message += (f"; resume from the checkpoint at step {int(files[-1].stem[5:])} (t = "
                        f"{checkpoint.read_meta(files[-1])['t']:.5g} s) with: emps run --resume {out}")
        message = "; ".join(m for m in (message, anim_note) if m)
        try:
            if self.run_log is not None and not self.run_log.closed:
                self.log(f"{status}{': ' + message if message else ''}")
        except OutputFailed:
            pass
        for w in self.writers:
            w.close()
        self.snaps.close()
        return self._finish(status, message, files)

    def _animate(self, status: str) -> tuple[Path | None, str]:
        """The run's animation from its VTU frames (``output.animation``, at least two frames; not
        after a failed output), timed as output; returns (its path or None, a note when it could
        not be made)."""
        if (status == "failed" or not getattr(self.sim.case.output, "animation", False) or self.pvd is None
                or len(self.pvd.entries) < 2):
            return None, ""
        t0 = time.perf_counter()
        try:
            from emps.outputs.animation import write_animation

            return Path(write_animation(self.out)), ""
        except KeyboardInterrupt:
            return None, "the animation was not made (interrupted): make it with emps animate"
        except Exception as e:  # never a crash: the run itself is done
            return None, f"the animation could not be made ({type(e).__name__}: {one_line(e)})"
        finally:
            self.loop.output_s += time.perf_counter() - t0

    def _finish(self, status: str, message: str, files) -> RunResult:
        sim, case, p, loop, out = self.sim, self.sim.case, self.sim.particles, self.loop, self.out
        prm = sim.params
        n_part = p.n_total - p.n_out
        summary = {
            "case": case.case.name, "dim": case.case.dim, "status": status, "message": message,
            "n_fluid": p.n_fluid, "n_wall": p.n_wall, "n_dummy": p.n_dummy, "n_out": p.n_out,
            "steps": sim.steps, "t_end": sim.t, "wall_time_s": loop.loop_s, "compile_time_s": loop.compile_s,
            "output_time_s": loop.output_s, "checkpoint_time_s": loop.checkpoint_s,
            "particle_steps_per_s": n_part * sim.steps / loop.loop_s if loop.loop_s > 0 else 0.0,
            "dt_min_s": loop.dt_min if sim.steps and math.isfinite(loop.dt_min) else None,
            "dt_max_s": loop.dt_max if sim.steps else None,
            "threads": numba.get_num_threads(), "emps_version": __version__, "numba_version": numba.__version__,
            "signal": self.stop.name,
            "checkpoint": str(files[-1].relative_to(out)) if files else None,
            "animation": _relative(getattr(self, "animation", None), out),
            "resumed_at_steps": loop.resumed_at,
            "derived": {
                "l0_m": prm.l0, "sound_speed_m_s": prm.sound_speed,
                "n0_density": prm.c_density.n0, "n0_gradient": prm.c_gradient.n0, "n0_laplacian": prm.c_laplacian.n0,
                "lambda0_m2": prm.c_laplacian.lambda0 * prm.l0**2,
                "pressure": prm.pressure.describe(), "wall": sim.wall.describe(),
                "moving_walls": sim.moving.describe(),
                "neighbour_builds": sim.list_builds[0], "neighbour_early_builds": sim.list_builds[1],
                "max_velocity_bound_m_s": prm.max_velocity,
            },
            "particles_out": sim.out_log,
            "parameters": resolved(case),
        }
        try:
            write_json(out / rf.SUMMARY, summary)
        except OSError as e:
            summary["status"] = "failed"
            summary["message"] = "; ".join(m for m in (message, f"writing summary.json failed: {e.strerror or e}") if m)
        probes = {"t": np.array([r[0] for r in loop.rows])}
        for k, name in enumerate(sim.probes.names):
            probes[name] = np.array([r[k + 1] for r in loop.rows])
        forces = {}
        if sim.forces is not None:
            forces["t"] = np.array([r[0] for r in loop.force_rows])
            for k, name in enumerate(sim.forces.columns):
                forces[name] = np.array([r[k + 1] for r in loop.force_rows])
        return RunResult(summary, probes, out, forces)
