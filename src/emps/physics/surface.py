"""Free-surface models (case section ``[surface]``): which particles get P = 0.

- ``number-density`` (the report's): n*_i < beta n0 (``pressure.surface_threshold``);
- ``asymmetry``: n*_i < beta n0 *and* the neighbourhood is one-sided: |F_i| > alpha F_flat with
  the auxiliary vector F_i = (1/n0) sum_j (x_i - x_j)/r_ij w(r_ij) (Khayyer, Gotoh & Shao 2009;
  zero for a full neighbourhood) and F_flat its value in the top row of a flat lattice surface
  (``flat_surface_asymmetry``); ``alpha`` is ``surface.asymmetry``. A particle in a thin sheet
  pressed on a wall has a low n* but the wall's particles fill its other side, so it is not
  flagged (with the summation density this changes nothing: both laws are 0 below beta n0
  anyway; docs/method.md);
- ``none``: no particle is forced to P = 0 (with ``continuity`` the density of a free surface
  stays near n0 and its pressure near 0 by itself).

n* in both tests is the summation over fluid, wall and dummy particles, computed in the same
pass (with the one-layer wall, F sees its one layer of particles only); the auxiliary sum is
``pairs.offset_sums`` (power 1). A model is a class (``emps.physics.model``): its section
``Config``, its constants in ``SurfaceParams`` (``prm.surface_f2``), its registry entry
``@SURFACE_MODELS.register`` and its branch in ``on_surface``. Notation: ``emps.physics``.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import Field

from emps.physics.kernel import lattice_offsets, weight_np
from emps.physics.model import Family, Model, Section

SURFACE_MODELS = Family("free-surface", default="number-density")
SURFACE_DENSITY, SURFACE_ASYMMETRY, SURFACE_NONE = 0, 1, 2


class SurfaceParams(NamedTuple):
    """The constants of a free-surface model in the step, by the names the step's ``StepParams``
    has them under (``prm.surface_f2``)."""

    surface_model: int = -1  #: the model's ``code``
    surface_f2: float = 0.0  #: (alpha F_flat n0)^2: the asymmetry test on the unscaled squared sum (0 for the others)


class _NoKeys(Model):
    def params(self):
        return SurfaceParams(surface_model=self.code)


@SURFACE_MODELS.register
class NumberDensitySurface(_NoKeys):
    """n*_i < beta n0 (the report's test)."""

    name = "number-density"
    code = SURFACE_DENSITY

    class Config(Section):
        model: Literal["number-density"] = "number-density"


@SURFACE_MODELS.register
class AsymmetrySurface(Model):
    """n*_i < beta n0 and |F_i| > alpha F_flat."""

    name = "asymmetry"
    code = SURFACE_ASYMMETRY

    class Config(Section):
        model: Literal["asymmetry"] = "asymmetry"
        asymmetry: Annotated[float, Field(gt=0, le=1)] = 0.5  #: alpha: |F| > alpha F_flat

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        f_flat = flat_surface_asymmetry(ctx.radius_density, ctx.dim)
        self.f2 = (cfg.asymmetry * f_flat * ctx.c_density.n0) ** 2

    def params(self):
        return SurfaceParams(surface_model=self.code, surface_f2=float(self.f2))


@SURFACE_MODELS.register
class NoSurface(_NoKeys):
    """No particle is forced to P = 0."""

    name = "none"
    code = SURFACE_NONE

    class Config(Section):
        model: Literal["none"] = "none"


def flat_surface_asymmetry(radius: float, dim: int) -> float:
    """|F| of a particle in the top row of a flat, perfect lattice (dimensionless): the
    neighbours are the lattice points at or below its row, ``F = (1/n0) sum (x_i - x_j)/r w``."""
    pts = lattice_offsets(radius, dim)
    r = np.sqrt((pts**2).sum(axis=1))
    w = weight_np(1.0 / r, radius)
    n0 = float(w.sum())
    below = pts[:, -1] <= 0
    return float(np.abs((-pts[below, -1] / r[below] * w[below]).sum()) / n0)


@njit(inline="always", cache=True)
def on_surface(model, n_star, f2, prm):
    """Is a particle of summation number density ``n_star`` and squared auxiliary sum ``f2``
    (``density.density_terms_row``, not yet divided by n0^2) on the free surface? ``model``: the
    model's code; ``prm`` (the step's ``StepParams``) holds ``pressure_n_surface`` (beta n0) and
    ``surface_f2`` ((alpha F_flat n0)^2)."""
    if model == SURFACE_NONE:
        return False
    if n_star >= prm.pressure_n_surface:
        return False
    if model == SURFACE_DENSITY:
        return True
    return f2 > prm.surface_f2
