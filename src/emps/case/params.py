"""The derived parameters of a run: every constant the step needs, computed once from the validated
case (``emps.case.schema.Case``) and frozen. Notation: ``emps.physics``.

``RunParameters.from_case(case, total_layers)`` is the one place where the radii become metres,
the lattice constants (n0, lambda0) are summed, the operators' coefficients, the pressure model and
its sound speed, the time-step limits, the collision distance, the 0.5 l0 distance floor, the
list skin and the domain bounds are derived. The compiled step receives them by name as a
``StepParams`` named tuple (``emps.stepper.params``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emps.case.schema import Case
from emps.geometry.lattice import domain_bounds
from emps.physics.density import DENSITY_MODELS, SHIFTING_MODELS, SURFACE_MODELS, flat_surface_asymmetry
from emps.physics.kernel import LatticeConstants
from emps.physics.operators import GRADIENT_MODELS, LAPLACIAN_MODELS, laplacian_coefficient
from emps.physics.pairs import COLLISION_MODELS
from emps.physics.pressure import PressureModel, make_pressure_model


@dataclass(frozen=True)
class RunParameters:
    """Derived constants of one run (SI units)."""

    dim: int
    l0: float  #: m, particle spacing
    re_density: float  #: m, re of eq 5
    re_gradient: float  #: m, re of eq 7 / 13
    re_laplacian: float  #: m, re of eq 8 / 17
    c_density: LatticeConstants  #: lattice sums of re_density (n0 of eq 5: ``c_density.n0``)
    c_gradient: LatticeConstants
    c_laplacian: LatticeConstants
    laplacian_model: int  #: code in ``physics.operators.LAPLACIAN_MODELS``
    gradient_model: int  #: code in ``physics.operators.GRADIENT_MODELS``
    laplacian_coef: float  #: eq 8 / 17 factor (docs/method.md)
    gradient_coef: float  #: d / n0 of eq 7
    pressure_model: PressureModel
    sound_speed: float  #: m/s, the case's or the pressure model's, whichever is larger
    density: float  #: kg/m^3
    viscosity: float  #: m^2/s, kinematic
    gravity: tuple  #: m/s^2, d components
    collision_model: int  #: code in ``physics.pairs.COLLISION_MODELS``
    collision_distance: float  #: m
    restitution: float
    floor: float  #: m, distance floor of the carried-pressure averages: 0.5 l0
    smoothing: float  #: alpha of ``pressure.smoothing``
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
    density_model: int = 0  #: code in ``physics.density.DENSITY_MODELS``
    surface_model: int = 0  #: code in ``physics.density.SURFACE_MODELS``
    divergence_coef: float = 0.0  #: d / n0 of the divergence (re of the number density)
    diffusion_coef: float = 0.0  #: 1/s, delta l0 c 2d / (n0 lambda0 l0^2) of the density diffusion
    hydrostatic_n: tuple = (0.0, 0.0, 0.0)  #: 1/m, n0 rho g / K: the hydrostatic gradient of n
    surface_f2: float = 0.0  #: (alpha F_flat n0)^2: the asymmetry test on the unscaled squared sum
    shifting_model: int = 0  #: code in ``physics.density.SHIFTING_MODELS``
    shift_coef: float = 0.0  #: m^2, A l0^2 2d / n0 of the Fickian shift
    dpc_background: float = 0.0  #: lambda of the dynamic collision
    dpc_background_min: float = 0.0  #: Pa

    @classmethod
    def from_case(cls, case: Case, total_layers: int) -> RunParameters:
        """The parameters of ``case`` with a wall ``total_layers`` deep (the domain bounds follow it)."""
        d = case.case.dim
        l0 = case.resolution.l0
        k = case.kernel
        c_n = LatticeConstants.compute(k.radius_density, d)
        c_g = LatticeConstants.compute(k.radius_gradient, d)
        c_l = LatticeConstants.compute(k.radius_laplacian, d)
        lap_model = LAPLACIAN_MODELS[case.laplacian.model]
        rho = case.fluid.density
        pm = make_pressure_model(case.pressure, c_n.n0, rho, case.fluid.sound_speed)
        c = max(case.fluid.sound_speed, math.sqrt(pm.bulk_modulus / rho))
        nu = case.fluid.viscosity
        lo, hi = domain_bounds(case.geometry.tank, l0, total_layers)
        t = case.time
        g3 = [float(v) for v in case.fluid.gravity] + [0.0] * (3 - d)
        n_h = tuple(c_n.n0 * rho * gk / pm.bulk_modulus for gk in g3)
        f_flat = flat_surface_asymmetry(k.radius_density, d)
        return cls(
            dim=d, l0=l0,
            re_density=k.radius_density * l0, re_gradient=k.radius_gradient * l0, re_laplacian=k.radius_laplacian * l0,
            c_density=c_n, c_gradient=c_g, c_laplacian=c_l,
            laplacian_model=lap_model, gradient_model=GRADIENT_MODELS[case.gradient.model],
            laplacian_coef=laplacian_coefficient(lap_model, c_l, d, l0), gradient_coef=d / c_g.n0,
            pressure_model=pm, sound_speed=c, density=rho, viscosity=nu,
            gravity=tuple(float(v) for v in case.fluid.gravity),
            collision_model=COLLISION_MODELS[case.collision.model], collision_distance=case.collision.distance * l0, restitution=case.collision.restitution,
            floor=0.5 * l0, smoothing=case.pressure.smoothing,
            skin=case.neighbours.skin * l0, half_skin=0.5 * case.neighbours.skin * l0, interval=case.neighbours.interval,
            lo=tuple(float(v) for v in lo), hi=tuple(float(v) for v in hi),
            max_velocity=case.stability.max_velocity or 2.0 * c,
            cfl_l0=t.cfl * l0, visc_limit=t.viscous_number * l0**2 / nu if nu > 0 else math.inf,
            max_step=t.max_step or math.inf, fixed_step=t.fixed_step or 0.0,
            density_model=DENSITY_MODELS[case.density.model], surface_model=SURFACE_MODELS[case.surface.model],
            divergence_coef=d / c_n.n0,
            diffusion_coef=case.density.diffusion * l0 * c * 2 * d / (c_n.n0 * c_n.lambda0 * l0 * l0),
            hydrostatic_n=n_h, shifting_model=SHIFTING_MODELS[case.shifting.model],
            shift_coef=case.shifting.coefficient * l0 * l0 * 2 * d / c_n.n0, surface_f2=(case.surface.asymmetry * f_flat * c_n.n0) ** 2,
            dpc_background=case.collision.background, dpc_background_min=case.collision.background_min,
        )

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
