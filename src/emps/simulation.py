"""One run of a case: set-up, the time loop, outputs and the summary. The one way through emps.

    sim = Simulation(load_case("dambreak", {"time.end": 0.5}))
    result = sim.run("runs/dambreak")
    result.probes["front"]      # numpy array, m
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from . import __version__
from .config import Case, resolved
from .geometry import domain_bounds, fluid_particles
from .io.files import CsvWriter, write_json
from .io.snapshots import write_snapshot
from .io.vtu import PvdWriter
from .kernel import LatticeConstants
from .neighbours import NeighbourList, build_verlet, max_displacement
from .operators import GRADIENT_MODELS, LAPLACIAN_MODELS, LAP_STANDARD
from .particles import FLUID, OUT, Particles
from .pressure import make_pressure_model
from .probes import ProbeSet
from .stepper import TimeStep, correct, mark_out, predict
from .walls import WALL_MODELS
from .walls.one_layer import add_virtual_density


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


class Simulation:
    """Particles, operators and models of one case, ready to run."""

    def __init__(self, case: Case):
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
        if self.lap_model == LAP_STANDARD:
            self.lap_coef = 2 * d / (self.c_l.n0 * self.c_l.lambda0 * l0 * l0)  # eq 8
        else:  # eq 17 with the lattice normalisation (docs/method.md, "Laplacian")
            self.lap_coef = 2 * d / (self.c_l.inv_r_sum * l0 * l0)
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
        self._p_prm = self.pressure_model.kernel_params()
        self.wall_terms = self.wall.stepper_terms(self)
        self.t = 0.0
        self.steps = 0
        self.umax = 0.0
        self.out_log: list[dict] = []

    # -- one step ---------------------------------------------------------------------------
    def step(self, dt: float) -> float:
        """Advance by dt (s); returns the largest fluid speed (m/s)."""
        p, nl, case = self.particles, self.neighbours, self.case
        nl.ensure(p.x, p.kind, new_step=True)
        predict(p.x, p.u, p.kind, nl.nbr_off, nl.nbr, self.re_l, self.lap_coef, self.lap_model,
                case.fluid.viscosity, self.g, dt, p.n_fluid, self._lap, self.wall_terms)
        nl.ensure(p.x, p.kind, new_step=False)
        umax = correct(p.x, p.u, p.kind, nl.nbr_off, nl.nbr, dt, p.n_fluid, p.n_list, case.fluid.density,
                       case.collision.distance * self.l0, case.collision.restitution, self.re_n, self.re_g,
                       self.grad_coef, self.grad_model, self.pressure_model.code, self._p_prm, self.g, 0.5 * self.l0,
                       self._nstar, p.pressure, self._pmin, self._grad, self._ubuf, self._speed, self.wall_terms)
        p.number_density[: p.n_fluid] = self._nstar
        self.t += dt
        self.steps += 1
        self.umax = umax
        return umax

    def compile(self) -> float:
        """Compile (or load from cache) every kernel on a throw-away copy; returns seconds."""
        t0 = time.perf_counter()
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
        gone = mark_out(p.x, p.kind, self.lo, self.hi, p.n_fluid)
        for i in gone:
            self.out_log.append({"particle": int(i), "t": self.t, "step": self.steps,
                                 "position": [float(v) for v in p.x[i]]})
        if len(gone) and p.n_out > self.case.stability.max_out_fraction * p.n_fluid:
            raise RunUnstable(f"{p.n_out} of {p.n_fluid} fluid particles left the domain (limit "
                              f"{self.case.stability.max_out_fraction:.0%}); last: {self._describe_particle(int(gone[-1]), 'left the domain')}")

    def _describe_particle(self, i: int, what: str) -> str:
        p = self.particles
        x = p.x[i]
        r = np.sqrt(((p.x - x) ** 2).sum(axis=1)) if np.all(np.isfinite(x)) else np.full(p.n_total, np.nan)
        near = np.count_nonzero(r < self.re_n) - 1
        nearest = np.nanmin(np.where(np.arange(p.n_total) == i, np.inf, r)) if near >= 0 else float("nan")
        pos = ", ".join(f"{v:.4g}" for v in x)
        return (f"step {self.steps} (t = {self.t:.5g} s): fluid particle {i} at ({pos}) m: {what}; "
                f"{near} particles within re, nearest at {nearest:.3g} m, pressure {p.pressure[i]:.4g} Pa, "
                f"number density {p.number_density[i]:.4g} (n0 = {self.c_n.n0:.4g})")

    # -- the run ----------------------------------------------------------------------------
    def run(self, out: str | Path | None = None, progress: bool = True) -> RunResult:
        case = self.case
        out = Path(out) if out is not None else Path("runs") / case.case.name
        out.mkdir(parents=True, exist_ok=True)
        oc = case.output
        p = self.particles
        probe_csv = CsvWriter(out / "probes.csv", ["t"] + self.probes.names)
        pvd = PvdWriter(out) if oc.vtu else None
        (out / "snapshots").mkdir(exist_ok=True)
        fluid_top = p.x[: p.n_fluid, -1].max() + 0.5 * self.l0
        pmax = case.fluid.density * float(np.linalg.norm(self.g)) * fluid_top
        rows: list[list[float]] = []
        events = {"probe": oc.probe_interval, "vtu": oc.vtu_interval if oc.vtu else math.inf,
                  "snapshot": oc.snapshot_interval if oc.snapshots else math.inf}
        count = {k: 0 for k in events}
        t_end = case.time.end
        compile_s = self.compile()
        output_s = 0.0

        def emit(kinds):
            nonlocal output_s
            t0 = time.perf_counter()
            if "probe" in kinds:
                row = [self.t] + self.probes.sample(p)
                rows.append(row)
                probe_csv.row(row)
            if "vtu" in kinds and pvd is not None:
                act = p.kind != OUT
                pvd.write(self.t, p.x[act], {"velocity": p.u[act], "pressure": p.pressure[act],
                                             "number_density": p.number_density[act], "kind": p.kind[act]})
            if "snapshot" in kinds:
                write_snapshot(out / "snapshots" / f"snapshot_{count['snapshot']:04d}.png", p, self.t, self.l0, pmax,
                               case.case.name)
            output_s += time.perf_counter() - t0

        self.neighbours.build(p.x, p.kind)
        p.number_density[: p.n_fluid] = self._initial_density()
        emit(list(events))
        for k in events:
            count[k] = 1
        bar = None
        if progress and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=round(t_end, 9), unit="s", desc=case.case.name, file=sys.stderr,
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.3f}/{total:.3f} s [{elapsed}<{remaining}{postfix}]")
        status, message = "completed", ""
        dt_min, dt_max = math.inf, 0.0
        t_loop0 = time.perf_counter()
        last_bar = self.t
        try:
            while self.t < t_end * (1 - 1e-12):
                dt = self.timestep(self.umax)
                nxt = min([count[k] * events[k] for k in events] + [t_end])
                clamped = self.t + dt >= nxt * (1 - 1e-12)
                if clamped:
                    dt = nxt - self.t
                self.step(dt)
                dt_min, dt_max = min(dt_min, dt), max(dt_max, dt)
                if clamped:
                    self.t = nxt
                self.check()
                due = [k for k in events if self.t >= count[k] * events[k] * (1 - 1e-12)]
                if due:
                    emit(due)
                    for k in due:
                        count[k] = int(math.floor(self.t / events[k] * (1 + 1e-12))) + 1
                    if bar is not None:
                        bar.update(self.t - last_bar)
                        last_bar = self.t
                        el = time.perf_counter() - t_loop0
                        bar.set_postfix_str(f"{self.steps / max(el, 1e-9):.0f} steps/s")
        except RunUnstable as e:
            status, message = "unstable", str(e)
            emit(["probe", "vtu", "snapshot"])
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at step {self.steps} (t = {self.t:.5g} s)"
        finally:
            loop_s = time.perf_counter() - t_loop0 - output_s
            probe_csv.close()
            if bar is not None:
                bar.close()
        if status == "completed" and oc.vtu and count["vtu"] * events["vtu"] > t_end + 1e-9 and pvd.entries[-1][0] < self.t - 1e-12:
            emit(["vtu"])
        n_part = p.n_total - p.n_out
        summary = {
            "case": case.case.name, "dim": case.case.dim, "status": status, "message": message,
            "n_fluid": p.n_fluid, "n_wall": p.n_wall, "n_dummy": p.n_dummy, "n_out": p.n_out,
            "steps": self.steps, "t_end": self.t, "wall_time_s": loop_s, "compile_time_s": compile_s,
            "output_time_s": output_s,
            "particle_steps_per_s": n_part * self.steps / loop_s if loop_s > 0 else 0.0,
            "dt_min_s": dt_min if self.steps else None, "dt_max_s": dt_max if self.steps else None,
            "threads": numba.get_num_threads(), "emps_version": __version__, "numba_version": numba.__version__,
            "derived": {
                "l0_m": self.l0, "sound_speed_m_s": self.sound_speed,
                "n0_density": self.c_n.n0, "n0_gradient": self.c_g.n0, "n0_laplacian": self.c_l.n0,
                "lambda0_m2": self.c_l.lambda0 * self.l0**2,
                "pressure": self.pressure_model.describe(), "wall": self.wall.describe(),
                "neighbour_builds": self.neighbours.builds, "neighbour_early_builds": self.neighbours.early_builds,
                "max_velocity_bound_m_s": self.max_velocity,
            },
            "particles_out": self.out_log,
            "parameters": resolved(case),
        }
        write_json(out / "summary.json", summary)
        probes = {"t": np.array([r[0] for r in rows])}
        for k, name in enumerate(self.probes.names):
            probes[name] = np.array([r[k + 1] for r in rows])
        return RunResult(summary, probes, out)

    def _initial_density(self) -> np.ndarray:
        from .operators import number_density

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


def read_probes(path: str | Path) -> dict[str, np.ndarray]:
    """Read a run's ``probes.csv`` (or its folder) into arrays by column name."""
    path = Path(path)
    if path.is_dir():
        path = path / "probes.csv"
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, k] for k, n in enumerate(names)}

