"""One run of a case: set-up, the time loop, outputs and the summary. The one way through emps.

    sim = Simulation(load_case("dambreak", {"time.end": 0.5}))
    result = sim.run("runs/dambreak")
    result.probes["front"]      # numpy array, m
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from emps.case.params import RunParameters
from emps.case.schema import Case, CaseError
from emps.geometry.fluid import fluid_particles
from emps.outputs import runfolder as rf
from emps.outputs.forces import ForceSet
from emps.outputs.probes import ProbeSet
from emps.particles import FLUID, Particles
from emps.physics.density import DENSITY_CONTINUITY
from emps.physics.hydrostatic import hydrostatic_pressure
from emps.runtime.results import RunResult, RunUnstable
from emps.stepper.control import LEFT_DOMAIN, UNSTABLE
from emps.stepper.engine import Engine
from emps.walls import WALL_MODELS
from emps.walls.motion import MovingWalls


class ResumePoint(NamedTuple):
    """Where a resumed run continues (``Simulation.from_checkpoint``): the checkpoint (None: the run
    starts again from the beginning), the run's folder, and the notes about damaged checkpoints."""

    checkpoint: object
    folder: Path
    notes: list


class Simulation:
    """Particles, parameters, wall model, probes and stepper of one case, ready to run.

    ``params`` (``emps.case.params.RunParameters``) holds every derived constant of the run;
    ``engine`` (``emps.stepper.engine.Engine``) is the stepper."""

    def __init__(self, case: Case):
        from emps.cache import configure
        from emps.runtime.resources import check_memory

        configure()  # numba's cache folder, before anything compiles (emps/cache.py)
        check_memory(case)  # refuse a case too big for the machine before any array exists
        self.case = case
        #: the checkpoint the next ``run`` continues from (``from_checkpoint``); None: from the start
        self.resume_point: ResumePoint | None = None
        self.wall = WALL_MODELS[case.wall.model](case)
        wall_x, dummy_x = self.wall.build()
        self.particles = Particles.from_blocks(fluid_particles(case), wall_x, dummy_x)
        self.params = RunParameters.from_case(case, self.wall.total_layers)
        self.probes = ProbeSet(case, self.params.re_gradient)
        #: the wall parts of forces.csv (``output.forces``; None when off)
        self.forces = ForceSet(case, self.params, self.wall, self.particles.n_fluid) if case.output.forces else None
        self.out_log: list[dict] = []
        p = self.particles
        #: the moving wall parts (``[[motion]]``; walls/motion.py)
        self.moving = MovingWalls(case, self.wall, p.n_fluid, p.n_wall, p.x)
        if case.run.device == "cuda":
            from emps.gpu import make_engine  # (numba-cuda is imported only for a GPU run)

            self.engine = make_engine(self.particles, self.params, self.wall)
        else:
            self.engine = Engine(self.particles, self.params, self.wall, moving=self.moving)
        if self.params.number_density.code == DENSITY_CONTINUITY:
            self._hydrostatic_start()

    @property
    def l0(self) -> float:
        """The particle spacing (m)."""
        return self.params.l0

    # time, step count and largest speed live in the engine's clock
    @property
    def t(self) -> float:
        return self.engine.t

    @property
    def steps(self) -> int:
        return self.engine.steps

    @property
    def umax(self) -> float:
        return self.engine.umax

    @property
    def dt_min(self) -> float:
        """The smallest step taken so far (s), the steps shortened to land on an output time left
        out (inf before the first full step)."""
        return self.engine.dt_min

    @property
    def list_builds(self) -> tuple[int, int]:
        """(neighbour-list builds, early builds)."""
        return self.engine.builds, self.engine.early_builds

    # -- one step ---------------------------------------------------------------------------
    def step(self, dt: float) -> float:
        """Advance by dt (s); returns the largest fluid speed (m/s). Fluid particles that leave
        the domain are taken out (and logged) at once."""
        self.advance_engine(math.inf, max_steps=1, dt=dt, raise_unstable=False)
        return self.umax

    def advance_engine(self, t_stop: float, max_steps: int = 2**62, dt: float = 0.0, raise_unstable: bool = True,
                       stop=None) -> None:
        """Run the engine to ``t_stop`` (or ``max_steps`` steps): particles that leave the domain
        are logged and the lists rebuilt; an unstable run raises ``RunUnstable``. Compiled calls
        are kept to about 2 million particle-steps each; ``stop`` (the run loop's signal flag,
        ``runtime.interrupt.StopRequest``, if any) is looked at between calls, so that Ctrl-C is
        seen within a second (the GPU engine asks for longer calls: ``GpuEngine.call_particle_steps``)."""
        eng = self.engine
        s0 = self.steps
        chunk = max(1, getattr(eng, "call_particle_steps", 2_000_000) // max(1, self.particles.n_total))
        while True:
            left = max_steps - (self.steps - s0)
            if left <= 0:
                return
            if stop is not None and stop.signum is not None and self.steps > s0:
                return
            reason = eng.advance(t_stop, max_steps=min(left, chunk), dt=dt)
            if reason == UNSTABLE:
                if raise_unstable:
                    self.check()
                return
            if reason == LEFT_DOMAIN:
                self._log_out(eng.left_domain())
                eng.rebuild(early=True)
            if eng.clamped:  # the last step was shortened to land on t_stop
                return

    def _log_out(self, gone) -> None:
        p = self.particles
        for i in gone:
            self.out_log.append({"particle": int(p.ids[i]), "t": self.t, "step": self.steps,
                                 "position": [float(v) for v in p.x[i]]})
        if len(gone) and p.n_out > self.case.stability.max_out_fraction * p.n_fluid:
            raise RunUnstable(f"{p.n_out} of {p.n_fluid} fluid particles left the domain (limit "
                              f"{self.case.stability.max_out_fraction:.0%}); last: "
                              f"{self._describe_particle(int(gone[-1]), 'left the domain')}")

    def compile(self) -> float:
        """Compile (or load from cache) every kernel of this case on a throw-away copy; returns seconds.

        On a cold cache the passes compile in a second process meanwhile (``stepper.warmup``)."""
        from emps.stepper.warmup import passes_in_background

        t0 = time.perf_counter()
        helper = passes_in_background(self.case) if self.engine.cache_is_cold() else None
        try:
            self.probes.sample(self.particles)  # (read-only: the probes' compiled sums and cluster search)
            if self.forces is not None:
                self.sample_forces()
            scratch = Simulation(self.case)
            scratch.engine.rebuild()  # the list build, while the passes compile in the helper
            if helper is not None:
                helper.wait()
            scratch.advance_engine(math.inf, max_steps=2, dt=1e-9, raise_unstable=False)
            scratch._initial_density()
        finally:
            if helper is not None and helper.poll() is None:  # interrupted: the helper goes too
                helper.kill()
                helper.wait()
        return time.perf_counter() - t0

    def check(self) -> None:
        """Take out particles that left the domain; raise RunUnstable on NaN or runaway speed."""
        p = self.particles
        vmax = self.params.max_velocity
        if not math.isfinite(self.umax) or self.umax > vmax:
            speed = np.sqrt((p.u[: p.n_fluid] ** 2).sum(axis=1))
            speed[p.kind[: p.n_fluid] != FLUID] = 0
            bad = np.nonzero(~np.isfinite(speed) | (speed > vmax))[0]
            i = int(bad[0]) if len(bad) else int(np.nanargmax(speed))
            raise RunUnstable(self._describe_particle(i, "NaN velocity" if not math.isfinite(speed[i]) else
                                                      f"speed {speed[i]:.3g} m/s above the bound {vmax:.3g} m/s"))
        # the engine takes particles out itself; a NaN position is no way out
        nf = p.n_fluid
        bad = np.nonzero((p.kind[:nf] == FLUID) & ~np.isfinite(p.x[:nf]).all(axis=1))[0]
        if len(bad):
            raise RunUnstable(self._describe_particle(int(bad[0]), "NaN position"))

    def _describe_particle(self, i: int, what: str) -> str:
        """One line on fluid particle ``i``: step, time, place, what went wrong, its neighbourhood
        (particles of each kind within re_n, the nearest one) and its pressure and number density."""
        from emps.particles import KIND_NAMES, OUT

        p = self.particles
        x = p.x[i]
        pos = ", ".join(f"{v:.4g}" for v in x)
        head = f"step {self.steps} (t = {self.t:.5g} s): fluid particle {p.ids[i]} at ({pos}) m: {what}; "
        tail = (f"pressure {p.pressure[i]:.4g} Pa, number density {p.number_density[i]:.4g} "
                f"(n0 = {self.params.n0:.4g})")
        if not np.all(np.isfinite(x)):
            return head + "position not finite, no neighbourhood; " + tail
        r = np.sqrt(((p.x - x) ** 2).sum(axis=1))
        r[i] = np.inf
        r[p.kind == OUT] = np.inf
        r[~np.isfinite(r)] = np.inf
        within = np.nonzero(r < self.params.re_density)[0]
        kinds = np.bincount(p.kind[within], minlength=4)
        counts = ", ".join(f"{kinds[k]} {KIND_NAMES[k]}" for k in range(3) if kinds[k])
        j = int(np.argmin(r))
        if math.isfinite(r[j]):
            sj = float(np.sqrt((p.u[j] ** 2).sum()))
            near = (f"nearest: {KIND_NAMES[int(p.kind[j])]} particle {p.ids[j]} at {r[j]:.3g} m "
                    f"({r[j] / self.l0:.2f} l0) moving at {sj:.3g} m/s")
        else:
            near = "no other particle"
        return head + f"{len(within)} particles within re ({counts or 'none'}), {near}; " + tail

    # -- the run ----------------------------------------------------------------------------
    @classmethod
    def from_checkpoint(cls, folder: str | Path, case=None, overrides=None, progress: bool = False) -> Simulation:
        """A simulation that continues the run in ``folder`` from its newest checkpoint when run
        (in the same folder). ``case`` and ``overrides`` may change only the keys listed in
        ``checkpoint.RESUME_MAY_CHANGE`` (the end time, the checkpoint policy, the memory limit).

        Damaged checkpoints newer than the one used are reported (stderr, and run.log when the run
        starts). A folder with no usable checkpoint whose run is known (``summary.json`` holds the
        resolved case from the start of the run) starts that run again from the beginning, in the
        same folder; it then gives what the run done in one go gives. CaseError otherwise."""
        import json
        import sys

        from emps.runtime import checkpoint
        from emps.runtime.loop import announce_compile

        folder = Path(folder)
        ck, skipped = checkpoint.scan(folder)
        notes = [f"checkpoint {f} is damaged, skipped ({why})" for f, why in skipped]
        if ck is not None:
            new = checkpoint.resume_case(ck, case, overrides)
            if skipped:
                notes[-1] += f"; resuming from {ck.path.name}"
        else:
            try:
                params = json.loads((folder / rf.SUMMARY).read_text(encoding="utf-8"))["parameters"]
                if not isinstance(params, dict):
                    raise TypeError("parameters is not a table")
            except FileNotFoundError:
                checkpoint.latest(folder)  # raises: no checkpoint and no summary.json
                raise
            except (OSError, ValueError, KeyError, TypeError) as e:
                raise CaseError(f"--resume '{folder}': no usable checkpoint in {folder / checkpoint.FOLDER} and "
                                f"summary.json does not say which case it is ({type(e).__name__}: {e})") from None
            new = checkpoint.resume_case_of(params, case, overrides)
            notes.append(f"no usable checkpoint in {folder / checkpoint.FOLDER}: starting the run again from the "
                         "beginning")
        for n in notes:
            sys.stderr.write(f"emps: {n}\n")
        announce_compile(new, progress)
        sim = cls(new)
        sim.resume_point = ResumePoint(ck, folder, notes)
        return sim

    def run(self, out: str | Path | None = None, progress: bool = True, overwrite: bool = True) -> RunResult:
        """Run to ``time.end`` (or ``time.max_steps``), writing outputs and checkpoints in ``out``
        (default ``runs/<case name>``, or the resumed run's folder); see ``runtime.loop``.

        ``out`` is locked while the run writes it (``run.lock``; CaseError if another live run
        holds it). With ``overwrite=False`` a folder that already holds a run is refused
        (CaseError) instead of replaced (``emps run`` without ``--overwrite``); a resumed run
        writes into its own folder. A run refused before its first step leaves no folder behind.

        The summary's status is ``completed``, ``unstable`` (NaN, runaway speed, too many particles
        out), ``interrupted`` (SIGINT/SIGTERM: the step is finished and checkpointed) or ``failed``
        (an output could not be written, e.g. a full disk)."""
        from emps.outputs.runfolder import FolderLock, refuse_existing
        from emps.runtime.loop import RunLoop

        resume = self.resume_point
        own = resume.folder if resume is not None else None
        if out is None:
            out = own or Path("runs") / self.case.case.name
        out = Path(out)
        mine = own is not None and out.resolve() == Path(own).resolve()
        if not mine and not overwrite:
            refuse_existing(out)
        created = [d for d in [out, *out.parents] if not d.exists()]
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise CaseError(f"--out '{out}': cannot create the folder: {e.strerror or e}") from None
        lock = FolderLock(out)
        try:
            lock.acquire()
            if not mine and not overwrite:
                refuse_existing(out)  # (again: a run may have finished there since the first look)
            self.resume_point = None  # (a second run of this simulation continues from where it is)
            return RunLoop(self, out, progress, resume).run()
        finally:
            lock.release()
            for d in created:  # (only empty folders go: a run that wrote something keeps them)
                try:
                    d.rmdir()
                except OSError:
                    break

    def sample_forces(self) -> list[float]:
        """One row of forces.csv (without the time): the fluid's force and moment on the parts of
        ``output.forces`` in the current state (``outputs.forces``)."""
        return self.forces.sample(self.particles, self.steps == 0)

    def _hydrostatic_start(self) -> None:
        """The initial state of the ``continuity`` density model: the fluid at rest under gravity,
        n = n(P_hydrostatic) (``physics.hydrostatic.hydrostatic_pressure``, the pressure model's
        inverse), so that a still tank starts in equilibrium (no acoustic start-up transient)."""
        p, prm = self.particles, self.params
        nf = p.n_fluid
        ph = hydrostatic_pressure(p.x[:nf], prm.g, prm.density, prm.l0)
        p.number_density[:nf] = prm.pressure.number_density_at(ph)
        p.pressure[:nf] = ph

    def _initial_density(self) -> np.ndarray:
        """The fluid's number density at the start: the summation (eq 5), or the continuity
        model's state as set up."""
        if self.params.number_density.code == DENSITY_CONTINUITY:
            return self.particles.number_density[: self.particles.n_fluid].copy()
        return self.engine.number_density()


def run(case, out=None, overrides=None, progress: bool = False, overwrite: bool = True) -> RunResult:
    """Load a case (built-in name, path or Case), apply overrides, run it; see ``Simulation.run``
    (``overwrite=False``: refuse a folder that already holds a run, as ``emps run`` does)."""
    from emps.case.schema import load_case

    if not isinstance(case, Case):
        case = load_case(case, overrides)
    elif overrides:
        raise ValueError("overrides need a case name or path, not a loaded Case")
    return Simulation(case).run(out, progress=progress, overwrite=overwrite)


def resume(folder, overrides=None, progress: bool = False, case=None) -> RunResult:
    """Continue the run in ``folder`` from its newest checkpoint; see ``Simulation.from_checkpoint``."""
    return Simulation.from_checkpoint(folder, case, overrides, progress=progress).run(folder, progress=progress)


def read_probes(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run's ``probes.csv`` (or its folder) into arrays by column name."""
    path = Path(path)
    if path.is_dir():
        path = path / rf.PROBES
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, k] for k, n in enumerate(names)}

