"""The derived parameters of a run, computed once from the validated case
(``emps.case.sections.Case``) and frozen. Notation: ``emps.physics``.

``RunParameters.from_case(case, total_layers)`` is the one place where the radii become metres,
the lattice constants (n0, lambda0) are summed, the models of the families are built (each from
its own case section; ``emps.physics.model``: the pressure law first, since the sound speed of
the run follows it), and the time-step limits, the 0.5 l0 distance floor, the list skin and the
domain bounds are derived. The shared numbers are fields here; each family's constants are its
model object's (``run.collision.params()``). The compiled step receives them by name as a
``StepParams`` named tuple (``emps.stepper.params``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emps.case.sections import Case
from emps.geometry.lattice import domain_bounds
from emps.physics.collision import COLLISION_MODELS, CollisionModel
from emps.physics.density import DENSITY_MODELS
from emps.physics.kernel import LatticeConstants
from emps.physics.model import Context, Model
from emps.physics.operators import GRADIENT_MODELS, LAPLACIAN_MODELS, GradientModel, LaplacianModel
from emps.physics.pressure import PRESSURE_MODELS, PressureModel
from emps.physics.shifting import SHIFTING_MODELS
from emps.physics.surface import SURFACE_MODELS


@dataclass(frozen=True)
class RunParameters:
    """Derived constants of one run (SI units), and the run's model of each family."""

    dim: int
    l0: float  #: m, particle spacing
    re_density: float  #: m, re of eq 5
    re_gradient: float  #: m, re of eq 7 / 13
    re_laplacian: float  #: m, re of eq 8 / 17
    c_density: LatticeConstants  #: lattice sums of re_density (n0 of eq 5: ``c_density.n0``)
    c_gradient: LatticeConstants
    c_laplacian: LatticeConstants
    sound_speed: float  #: m/s, the case's or the pressure model's, whichever is larger
    density: float  #: kg/m^3
    viscosity: float  #: m^2/s, kinematic
    gravity: tuple  #: m/s^2, d components
    floor: float  #: m, distance floor of the carried-pressure averages: 0.5 l0
    skin: float  #: m, Verlet skin of the lists
    half_skin: float  #: m, half the skin: a particle that moved farther since the last build triggers one
    interval: int  #: steps between list rebuilds
    lo: tuple  #: m, lower corner of the domain (a fluid particle below it has left)
    hi: tuple  #: m, upper corner
    max_velocity: float  #: m/s, a faster particle stops the run as unstable
    cfl_l0: float  #: m, cfl * l0 of the time-step rule
    visc_limit: float  #: s, viscous_number l0^2 / nu (inf without viscosity)
    max_step: float  #: s (inf: none)
    fixed_step: float  #: s (0: adaptive)
    # the run's models (``emps.physics``), each with its derived constants
    pressure: PressureModel
    gradient: GradientModel
    laplacian: LaplacianModel
    number_density: Model  #: ``physics.density.DENSITY_MODELS``
    surface: Model  #: ``physics.surface.SURFACE_MODELS``
    collision: CollisionModel
    shifting: Model  #: ``physics.shifting.SHIFTING_MODELS``

    @classmethod
    def from_case(cls, case: Case, total_layers: int) -> RunParameters:
        """The parameters of ``case`` with a wall ``total_layers`` deep (the domain bounds follow it)."""
        d = case.case.dim
        l0 = case.resolution.l0
        k = case.kernel
        c_n = LatticeConstants.compute(k.radius_density, d)
        c_g = LatticeConstants.compute(k.radius_gradient, d)
        c_l = LatticeConstants.compute(k.radius_laplacian, d)
        rho = case.fluid.density
        g3 = tuple([float(v) for v in case.fluid.gravity] + [0.0] * (3 - d))
        ctx = Context(d, l0, rho, case.fluid.sound_speed, 0.0, g3, c_n, c_g, c_l, k.radius_density)
        pm = PRESSURE_MODELS.build(case.pressure, ctx)
        c = max(case.fluid.sound_speed, math.sqrt(pm.bulk_modulus / rho))
        ctx = ctx._replace(sound_speed=c, bulk_modulus=pm.bulk_modulus)
        nu = case.fluid.viscosity
        lo, hi = domain_bounds(case.geometry.tank, l0, total_layers)
        t = case.time
        return cls(
            dim=d, l0=l0,
            re_density=k.radius_density * l0, re_gradient=k.radius_gradient * l0, re_laplacian=k.radius_laplacian * l0,
            c_density=c_n, c_gradient=c_g, c_laplacian=c_l,
            sound_speed=c, density=rho, viscosity=nu,
            gravity=tuple(float(v) for v in case.fluid.gravity),
            floor=0.5 * l0,
            skin=case.neighbours.skin * l0, half_skin=0.5 * case.neighbours.skin * l0,
            interval=case.neighbours.interval,
            lo=tuple(float(v) for v in lo), hi=tuple(float(v) for v in hi),
            max_velocity=case.stability.max_velocity or 2.0 * c,
            cfl_l0=t.cfl * l0, visc_limit=t.viscous_number * l0**2 / nu if nu > 0 else math.inf,
            max_step=t.max_step or math.inf, fixed_step=t.fixed_step or 0.0,
            pressure=pm, gradient=GRADIENT_MODELS.build(case.gradient, ctx),
            laplacian=LAPLACIAN_MODELS.build(case.laplacian, ctx),
            number_density=DENSITY_MODELS.build(case.density, ctx), surface=SURFACE_MODELS.build(case.surface, ctx),
            collision=COLLISION_MODELS.build(case.collision, ctx), shifting=SHIFTING_MODELS.build(case.shifting, ctx),
        )

    @property
    def models(self) -> tuple:
        """The run's model of each family (pressure, gradient, Laplacian, number density, free
        surface, collision, shifting): their ``params()`` are the family records of ``StepParams``."""
        return (self.pressure, self.gradient, self.laplacian, self.number_density, self.surface, self.collision,
                self.shifting)

    @property
    def n0(self) -> float:
        """n0 of the number density (eq 5), dimensionless."""
        return self.c_density.n0

    @property
    def g(self) -> np.ndarray:
        """Gravity as an array ``[d]`` (m/s^2)."""
        return np.asarray(self.gravity, dtype=np.float64)

    @property
    def re_max(self) -> float:
        """The largest of the three radii (m)."""
        return max(self.re_density, self.re_gradient, self.re_laplacian)
