"""One run of a case: set-up, the time loop, outputs and the summary. The one way through emps.

    sim = Simulation(load_case("dambreak", {"time.end": 0.5}))
    result = sim.run("runs/dambreak")
    result.probes["front"]      # numpy array, m
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import Case
from .engine import J_CLAMPED, J_NACT, LEFT_DOMAIN, UNSTABLE, Engine
from .geometry import domain_bounds, fluid_particles
from .kernel import LatticeConstants
from .neighbours import NeighbourList, max_displacement
from .operators import GRADIENT_MODELS, LAPLACIAN_MODELS, laplacian_coefficient
from .particles import FLUID, Particles
from .pressure import make_pressure_model
from .probes import ProbeSet
from .stepper import TimeStep, correct, mark_out, predict
from .walls import WALL_MODELS
from .walls.one_layer import add_virtual_density
from .walls.terms import WALL_TERMS


class RunUnstable(RuntimeError):
    """The run went unstable; the message says what and where."""


@dataclass
class RunResult:
    summary: dict
    probes: dict[str, np.ndarray] = field(default_factory=dict)
    out: Path | None = None

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def exit_code(self) -> int:
        """The CLI's exit code for this run: 0 completed, 1 unstable or failed, 130/143 interrupted."""
        from .interrupt import EXIT_CODES

        status = self.summary["status"]
        if status == "completed":
            return 0
        if status == "interrupted":
            import signal

            return EXIT_CODES.get(getattr(signal, self.summary.get("signal") or "SIGINT"), 130)
        return 1


class Simulation:
    """Particles, operators and models of one case, ready to run.

    The time loop runs in the fast engine (``emps.engine``: fused passes, many steps per compiled
    call, fluid re-sorted by cell) when the wall model has engine terms (``walls.terms``: the
    multi-layer particle wall and the one-layer wall), else, or with ``engine=False``, in the
    reference two-stage step of ``stepper`` (one step per call)."""

    def __init__(self, case: Case, engine: bool = True):
        from .resources import check_memory

        check_memory(case)  # refuse a case too big for the machine before any array exists
        self.case = case
        d = case.case.dim
        l0 = case.resolution.l0
        k = case.kernel
        self.l0 = l0
        self.wall = WALL_MODELS[case.wall.model](case)
        wall_x, dummy_x = self.wall.build()
        self.particles = Particles.from_blocks(fluid_particles(case), wall_x, dummy_x)
        self.c_n = LatticeConstants.compute(k.radius_density, d)
        self.c_g = LatticeConstants.compute(k.radius_gradient, d)
        self.c_l = LatticeConstants.compute(k.radius_laplacian, d)
        self.re_n, self.re_g, self.re_l = (k.radius_density * l0, k.radius_gradient * l0, k.radius_laplacian * l0)
        self.grad_coef = d / self.c_g.n0
        self.lap_model = LAPLACIAN_MODELS[case.laplacian.model]
        self.lap_coef = laplacian_coefficient(self.lap_model, self.c_l, d, l0)  # eq 8 / 17 (docs/method.md)
        self.grad_model = GRADIENT_MODELS[case.gradient.model]
        rho = case.fluid.density
        self.pressure_model = make_pressure_model(case.pressure, self.c_n.n0, rho, case.fluid.sound_speed)
        self.sound_speed = max(case.fluid.sound_speed, math.sqrt(self.pressure_model.bulk_modulus / rho))
        self.timestep = TimeStep(case, self.sound_speed)
        self.g = np.asarray(case.fluid.gravity, dtype=np.float64)
        re_max = max(self.re_n, self.re_g, self.re_l)
        p = self.particles
        self.neighbours = NeighbourList(re_max, case.neighbours.skin * l0, case.neighbours.interval, p.n_list, p.n_fluid)
        self.lo, self.hi = domain_bounds(case.geometry.tank, l0, self.wall.total_layers)
        self.max_velocity = case.stability.max_velocity or 2.0 * self.sound_speed
        self.probes = ProbeSet(case, self.re_g)
        n = p.n_total
        self._lap = np.zeros((p.n_fluid, d))
        self._grad = np.zeros((p.n_fluid, d))
        self._ubuf = np.zeros((p.n_fluid, d))
        self._speed = np.zeros(p.n_fluid)
        self._pmin = np.zeros(n)
        self._nstar = np.zeros(p.n_fluid)
        self._pbuf = np.zeros(p.n_fluid)  # pressure smoothing
        self._p_prm = self.pressure_model.kernel_params()
        self.wall_terms = self.wall.stepper_terms(self)
        self._t, self._steps, self._umax = 0.0, 0, 0.0
        self.out_log: list[dict] = []
        use = engine and (getattr(self.wall, "engine_code", None) is not None or case.wall.model in WALL_TERMS)
        self.engine = Engine(self) if use else None
        if self.engine is not None:  # a wall model's diagnostics may now live in the engine's data
            self.wall_terms = getattr(self.wall, "_terms", self.wall_terms)

    # time, step count and largest speed live in the engine's state when there is one
    @property
    def t(self) -> float:
        return self.engine.t if self.engine is not None else self._t

    @t.setter
    def t(self, v: float) -> None:
        if self.engine is not None:
            self.engine.st[0] = v
        self._t = v

    @property
    def steps(self) -> int:
        return self.engine.steps if self.engine is not None else self._steps

    @steps.setter
    def steps(self, v: int) -> None:
        if self.engine is not None:
            self.engine.si[0] = v
        self._steps = v

    @property
    def umax(self) -> float:
        return self.engine.umax if self.engine is not None else self._umax

    @umax.setter
    def umax(self, v: float) -> None:
        if self.engine is not None:
            self.engine.st[2] = v
        self._umax = v

    @property
    def list_builds(self) -> tuple[int, int]:
        """(neighbour-list builds, early builds) of the engine or the reference lists."""
        nl = self.engine if self.engine is not None else self.neighbours
        return nl.builds, nl.early_builds

    # -- one step ---------------------------------------------------------------------------
    def step(self, dt: float) -> float:
        """Advance by dt (s); returns the largest fluid speed (m/s). With the engine, fluid
        particles that leave the domain are taken out (and logged) at once."""
        if self.engine is not None:
            self.advance_engine(math.inf, max_steps=1, dt=dt, raise_unstable=False)
            return self.umax
        p, nl, case = self.particles, self.neighbours, self.case
        nl.ensure(p.x, p.kind, new_step=True)
        predict(p.x, p.u, p.kind, nl.nbr_off, nl.nbr, self.re_l, self.lap_coef, self.lap_model,
                case.fluid.viscosity, self.g, dt, p.n_fluid, self._lap, self.wall_terms)
        nl.ensure(p.x, p.kind, new_step=False)
        umax = correct(p.x, p.u, p.kind, nl.nbr_off, nl.nbr, dt, p.n_fluid, p.n_list, case.fluid.density,
                       case.collision.distance * self.l0, case.collision.restitution, self.re_n, self.re_g,
                       self.grad_coef, self.grad_model, self.pressure_model.code, self._p_prm, self.g, 0.5 * self.l0,
                       self._nstar, p.pressure, self._pmin, self._grad, self._ubuf, self._speed, self.wall_terms,
                       case.pressure.smoothing, self._pbuf)
        p.number_density[: p.n_fluid] = self._nstar
        self.t += dt
        self.steps += 1
        self.umax = umax
        return umax

    def advance_engine(self, t_stop: float, max_steps: int = 2**62, dt: float = 0.0, raise_unstable: bool = True) -> None:
        """Run the engine to ``t_stop`` (or ``max_steps`` steps): particles that leave the domain
        are logged and the lists rebuilt; an unstable run raises ``RunUnstable``. Compiled calls
        are kept to about 2 million particle-steps each; ``self.stop`` (the run loop's signal
        flag, if any) is looked at between calls, so that Ctrl-C is seen within a second."""
        eng = self.engine
        s0 = self.steps
        chunk = max(1, 2_000_000 // max(1, self.particles.n_total))
        while True:
            left = max_steps - (self.steps - s0)
            if left <= 0:
                return
            stop = getattr(self, "stop", None)
            if stop is not None and stop.signum is not None and self.steps > s0:
                return
            reason = eng.advance(t_stop, max_steps=min(left, chunk), dt=dt)
            if reason == UNSTABLE:
                if raise_unstable:
                    self.check()
                return
            if reason == LEFT_DOMAIN:
                self._log_out(np.nonzero(eng.outflag[: eng.si[J_NACT]])[0])
                eng.rebuild(early=True)
            if eng.si[J_CLAMPED]:  # the last step was shortened to land on t_stop
                return

    def _log_out(self, gone) -> None:
        p = self.particles
        for i in gone:
            self.out_log.append({"particle": int(p.ids[i]), "t": self.t, "step": self.steps,
                                 "position": [float(v) for v in p.x[i]]})
        if len(gone) and p.n_out > self.case.stability.max_out_fraction * p.n_fluid:
            raise RunUnstable(f"{p.n_out} of {p.n_fluid} fluid particles left the domain (limit "
                              f"{self.case.stability.max_out_fraction:.0%}); last: {self._describe_particle(int(gone[-1]), 'left the domain')}")

    def compile(self) -> float:
        """Compile (or load from cache) every kernel on a throw-away copy; returns seconds."""
        t0 = time.perf_counter()
        self.probes.sample(self.particles)  # (read-only: the probes' compiled sums and cluster search)
        if self.engine is not None:
            scratch = Simulation(self.case)
            scratch.advance_engine(math.inf, max_steps=2, dt=1e-9, raise_unstable=False)
            scratch._initial_density()
            return time.perf_counter() - t0
        saved = (self.particles.x.copy(), self.particles.u.copy(), self.particles.kind.copy(),
                 self.particles.pressure.copy(), self.particles.number_density.copy(), self.t, self.steps)
        nl = self.neighbours
        self.step(1e-9)
        max_displacement(self.particles.x, self.particles.x[: self.particles.n_fluid], self.particles.n_fluid)
        mark_out(self.particles.x, self.particles.kind.copy(), self.lo, self.hi, self.particles.n_fluid)
        p = self.particles
        p.x[:], p.u[:], p.kind[:], p.pressure[:], p.number_density[:], self.t, self.steps = saved
        nl.nbr = None
        nl.builds = nl.early_builds = 0
        self.wall_terms.wall_min.fill(np.inf)
        self.wall_terms.contacts.fill(0)
        return time.perf_counter() - t0

    def check(self) -> None:
        """Take out particles that left the domain; raise RunUnstable on NaN or runaway speed."""
        p = self.particles
        if not math.isfinite(self.umax) or self.umax > self.max_velocity:
            speed = np.sqrt((p.u[: p.n_fluid] ** 2).sum(axis=1))
            speed[p.kind[: p.n_fluid] != FLUID] = 0
            bad = np.nonzero(~np.isfinite(speed) | (speed > self.max_velocity))[0]
            i = int(bad[0]) if len(bad) else int(np.nanargmax(speed))
            raise RunUnstable(self._describe_particle(i, "NaN velocity" if not math.isfinite(speed[i]) else
                                                      f"speed {speed[i]:.3g} m/s above the bound {self.max_velocity:.3g} m/s"))
        if self.engine is not None:  # the engine takes particles out itself; a NaN position is no way out
            nf = p.n_fluid
            bad = np.nonzero((p.kind[:nf] == FLUID) & ~np.isfinite(p.x[:nf]).all(axis=1))[0]
            if len(bad):
                raise RunUnstable(self._describe_particle(int(bad[0]), "NaN position"))
            return
        gone = mark_out(p.x, p.kind, self.lo, self.hi, p.n_fluid)
        blown = [int(i) for i in gone if not np.all(np.isfinite(p.x[i]))]
        if blown:  # not particles that left: particles that blew up
            p.kind[gone] = FLUID
            raise RunUnstable(self._describe_particle(blown[0], "NaN position"))
        for i in gone:
            self.out_log.append({"particle": int(i), "t": self.t, "step": self.steps,
                                 "position": [float(v) for v in p.x[i]]})
        if len(gone) and p.n_out > self.case.stability.max_out_fraction * p.n_fluid:
            raise RunUnstable(f"{p.n_out} of {p.n_fluid} fluid particles left the domain (limit "
                              f"{self.case.stability.max_out_fraction:.0%}); last: {self._describe_particle(int(gone[-1]), 'left the domain')}")

    def _describe_particle(self, i: int, what: str) -> str:
        """One line on fluid particle ``i``: step, time, place, what went wrong, its neighbourhood
        (particles of each kind within re_n, the nearest one) and its pressure and number density."""
        from .particles import KIND_NAMES, OUT

        p = self.particles
        x = p.x[i]
        pos = ", ".join(f"{v:.4g}" for v in x)
        head = f"step {self.steps} (t = {self.t:.5g} s): fluid particle {p.ids[i]} at ({pos}) m: {what}; "
        tail = (f"pressure {p.pressure[i]:.4g} Pa, number density {p.number_density[i]:.4g} "
                f"(n0 = {self.c_n.n0:.4g})")
        if not np.all(np.isfinite(x)):
            return head + "position not finite, no neighbourhood; " + tail
        r = np.sqrt(((p.x - x) ** 2).sum(axis=1))
        r[i] = np.inf
        r[p.kind == OUT] = np.inf
        r[~np.isfinite(r)] = np.inf
        within = np.nonzero(r < self.re_n)[0]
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
    def from_checkpoint(cls, folder: str | Path, case=None, overrides=None) -> "Simulation":
        """A simulation that continues the run in ``folder`` from its newest checkpoint when run
        (in the same folder). ``case`` and ``overrides`` may change only the keys listed in
        ``checkpoint.RESUME_MAY_CHANGE`` (the end time, the checkpoint policy, the memory limit)."""
        from . import checkpoint

        ck = checkpoint.latest(folder)
        sim = cls(checkpoint.resume_case(ck, case, overrides))
        sim._resume = ck
        sim._resume_folder = Path(folder)
        return sim

    def run(self, out: str | Path | None = None, progress: bool = True) -> RunResult:
        """Run to ``time.end`` (or ``time.max_steps``), writing outputs and checkpoints in ``out``
        (default ``runs/<case name>``, or the resumed run's folder); see ``runloop``.

        The summary's status is ``completed``, ``unstable`` (NaN, runaway speed, too many particles
        out), ``interrupted`` (SIGINT/SIGTERM: the step is finished and checkpointed) or ``failed``
        (an output could not be written, e.g. a full disk)."""
        from .runloop import RunLoop

        if out is None:
            out = getattr(self, "_resume_folder", None) or Path("runs") / self.case.case.name
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        return RunLoop(self, out, progress).run()

    def _initial_density(self) -> np.ndarray:
        from .operators import number_density

        if self.engine is not None:
            return self.engine.number_density()
        out = np.zeros(self.particles.n_fluid)
        number_density(self.particles.x, self.particles.kind, self.neighbours.nbr_off, self.neighbours.nbr, self.re_n,
                       self.particles.n_fluid, out)
        add_virtual_density(self.particles.x, self.particles.kind, self.particles.n_fluid, self.wall_terms, out)
        return out


def run(case, out=None, overrides=None, progress: bool = False) -> RunResult:
    """Load a case (built-in name, path or Case), apply overrides, run it; see ``Simulation.run``."""
    from .config import load_case

    if not isinstance(case, Case):
        case = load_case(case, overrides)
    elif overrides:
        raise ValueError("overrides need a case name or path, not a loaded Case")
    return Simulation(case).run(out, progress=progress)


def resume(folder, overrides=None, progress: bool = False, case=None) -> RunResult:
    """Continue the run in ``folder`` from its newest checkpoint; see ``Simulation.from_checkpoint``."""
    return Simulation.from_checkpoint(folder, case, overrides).run(folder, progress=progress)


def read_probes(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run's ``probes.csv`` (or its folder) into arrays by column name."""
    path = Path(path)
    if path.is_dir():
        path = path / "probes.csv"
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, k] for k, n in enumerate(names)}

