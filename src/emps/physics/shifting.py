"""Particle shifting (case section ``[shifting]``): ``none``, or ``fickian`` (Lind et al. 2012, in MPS
form): after the corrector each fluid particle with n*_i >= beta n0 moves by
dx_i = -A l0^2 grad C_i, grad C_i = 2d/n0 sum_j (x_j - x_i) w / r^2 (the ``sum`` gradient of a
uniform concentration: zero in a full, symmetric neighbourhood, pointing to the crowded side
otherwise), A = ``shifting.coefficient``; particles at the free surface (n* < beta n0) are not
shifted (their one-sided neighbourhood is not disorder). With the continuity density the shifted
particle's n follows the hydrostatic gradient, n += (n0 rho g / K) . dx.

The concentration gradient is ``pairs.offset_sums`` (power 2), applied by the ``shift`` pass. A
model is a class (``emps.physics.model``): its section ``Config``, its constants in
``ShiftingParams`` (``prm.shifting_coef``), its registry entry ``@SHIFTING_MODELS.register``.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

from pydantic import Field

from emps.physics.model import Family, Model, Section

SHIFTING_MODELS = Family("shifting", default="none")
SHIFT_NONE, SHIFT_FICKIAN = 0, 1


class ShiftingParams(NamedTuple):
    """The constants of a shifting model in the step, by the names the step's ``StepParams`` has
    them under (``prm.shifting_coef``)."""

    shifting_model: int = -1  #: the model's ``code``
    shifting_coef: float = 0.0  #: m^2, A l0^2 2d / n0 of the Fickian shift (0 for none)


@SHIFTING_MODELS.register
class NoShifting(Model):
    name = "none"
    code = SHIFT_NONE

    class Config(Section):
        model: Literal["none"] = "none"

    def params(self):
        return ShiftingParams(shifting_model=self.code)


@SHIFTING_MODELS.register
class FickianShifting(Model):
    """dx_i = -A l0^2 grad C_i (Lind et al. 2012, in MPS form)."""

    name = "fickian"
    code = SHIFT_FICKIAN

    class Config(Section):
        model: Literal["fickian"] = "fickian"
        coefficient: Annotated[float, Field(gt=0, le=0.5)] = 0.01  #: A of the shift -A l0^2 grad C

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        l0, d = ctx.l0, ctx.dim
        self.coef = cfg.coefficient * l0 * l0 * 2 * d / ctx.c_density.n0

    def params(self):
        return ShiftingParams(shifting_model=self.code, shifting_coef=float(self.coef))
