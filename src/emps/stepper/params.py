"""``StepParams``: the run's constants as the compiled step reads them, by name.

Built once per run from ``emps.case.params.RunParameters`` and the neighbour grid
(``step_params``); a named tuple of plain numbers (numba passes it by value), so every pass reads
``prm.re_density`` rather than an index into an array. Its fields are the shared numbers below
and, after them, the fields of each model family's record (``FAMILY_PARAMS``: the run's model
makes it, ``emps.physics``), which carry their family's name: ``prm.pressure_scale``,
``prm.collision_range``, ``prm.gradient_model``. A field added to a family's record is a field
of ``StepParams`` with no change here. The record stays flat (numba's parallel loops take a named
tuple of numbers, not one of named tuples). Vectors are split into components (``g0``, ``g1``,
``g2``; the third is 0 in 2D).
"""

from __future__ import annotations

from typing import NamedTuple

from emps.physics.collision import CollisionParams
from emps.physics.density import NumberDensityParams
from emps.physics.operators import GradientParams, LaplacianParams
from emps.physics.pressure import PressureParams
from emps.physics.shifting import ShiftingParams
from emps.physics.surface import SurfaceParams

#: the shared numbers of the step (SI units; see ``RunParameters`` for each)
SHARED = [
    ("cfl_l0", float),  # m, cfl * l0
    ("sound_speed", float),  # m/s
    ("visc_limit", float),  # s
    ("max_step", float),  # s
    ("fixed_step", float),  # s (0: adaptive)
    ("viscosity", float),  # m^2/s
    ("density", float),  # kg/m^3
    ("g0", float), ("g1", float), ("g2", float),  # m/s^2, gravity by component
    ("re_laplacian", float), ("re_density", float), ("re_gradient", float),  # m
    ("floor", float),  # m, 0.5 l0
    ("half_skin", float),  # m, a particle that moved farther since the last build triggers a rebuild
    ("max_velocity", float),  # m/s
    ("lo0", float), ("lo1", float), ("lo2", float),  # m, domain box by component (the third unused in 2D)
    ("hi0", float), ("hi1", float), ("hi2", float),
    ("inv_cell", float),  # 1/m, inverse cell size of the neighbour grid
    ("r_list", float),  # m, list radius: the largest re plus the skin
    ("interval", int),  # steps between scheduled list rebuilds
    ("n_fluid", int),  # fluid slots (active and OUT)
    ("n_list", int),  # fluid and wall slots: the rows that have lists
    ("reach", int),  # cells each way of a neighbourhood block
    ("wall_wall", int),  # 1 if wall rows list wall neighbours (``min``/``cmps`` gradients need them)
    ("l0", float),  # m
]
#: the records of the model families, in the order of ``RunParameters.models``
FAMILY_PARAMS = (PressureParams, GradientParams, LaplacianParams, NumberDensityParams, SurfaceParams, CollisionParams,
                 ShiftingParams)

StepParams = NamedTuple("StepParams", SHARED + [(f, P.__annotations__[f]) for P in FAMILY_PARAMS for f in P._fields])
StepParams.__doc__ = """Constants of the compiled step: ``SHARED``, then the fields of ``FAMILY_PARAMS``."""


def step_params(run, grid, n_fluid: int, n_list: int, r_list: float) -> StepParams:
    """The ``StepParams`` of a run (``RunParameters`` ``run``) on the cell grid ``grid``."""
    g = list(run.gravity) + [0.0] * (3 - run.dim)
    lo = list(run.lo) + [0.0] * (3 - run.dim)
    hi = list(run.hi) + [0.0] * (3 - run.dim)
    families = {}
    for model in run.models:
        families.update(model.params()._asdict())
    return StepParams(
        cfl_l0=float(run.cfl_l0), sound_speed=float(run.sound_speed), visc_limit=float(run.visc_limit),
        max_step=float(run.max_step), fixed_step=float(run.fixed_step), viscosity=float(run.viscosity),
        density=float(run.density), g0=float(g[0]), g1=float(g[1]), g2=float(g[2]),
        re_laplacian=float(run.re_laplacian), re_density=float(run.re_density), re_gradient=float(run.re_gradient),
        floor=float(run.floor), half_skin=float(run.half_skin), max_velocity=float(run.max_velocity),
        lo0=float(lo[0]), lo1=float(lo[1]), lo2=float(lo[2]), hi0=float(hi[0]), hi1=float(hi[1]), hi2=float(hi[2]),
        inv_cell=float(grid.inv_h), r_list=float(r_list), interval=int(run.interval), n_fluid=int(n_fluid),
        n_list=int(n_list), reach=int(grid.reach), wall_wall=int(run.gradient.uses_minimum), l0=float(run.l0),
        **families,
    )
