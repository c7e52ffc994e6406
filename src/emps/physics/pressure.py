"""Pressure models: pressure (Pa) from the predicted number density n* (dimensionless).

A model is a class (``emps.physics.model``) with a ``name``, an integer ``code`` used by the
compiled kernel, its case section ``Config`` (``[pressure]``), a numpy reference ``evaluate(n)``
and ``bulk_modulus`` (Pa), the largest slope ``dP / d(n/n0)``, from which the time step takes the
model's sound speed ``sqrt(bulk_modulus / rho)``. Its constants reach the compiled step as
``PressureParams`` (``prm.pressure_scale``, ...). Register a new model with ``@PRESSURE_MODELS.register``
and give it its branch in ``state_pressure``; the tests run over the registry.

Every model sets P = 0 for free-surface particles, ``n* < beta n0`` (beta = ``surface_threshold``),
and never returns a negative pressure.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import Field

from emps.physics.model import Context, Family, Model, Section

PRESSURE_MODELS = Family("pressure", default="hyperbolic")

LINEAR, HYPERBOLIC = 0, 1


class PressureParams(NamedTuple):
    """The constants of a pressure model in the step (``state_pressure``), by the names the
    step's ``StepParams`` has them under (``prm.pressure_scale``)."""

    pressure_model: int = -1  #: the model's ``code``
    pressure_scale: float = 0.0  #: Pa: rho c^2 (linear), A (hyperbolic)
    pressure_n0: float = 0.0  #: initial number density
    pressure_n_surface: float = 0.0  #: beta n0: below it a particle is on the free surface (P = 0)
    pressure_n_fs: float = 0.0  #: zero of the hyperbola, n_fs (hyperbolic; 0 for linear)
    pressure_n_inf: float = 0.0  #: pole of the hyperbola, n0 (1 + Delta) (hyperbolic; 0 for linear)
    pressure_smoothing: float = 0.0  #: alpha of ``pressure.smoothing``


class PressureConfig(Section):
    """The keys every pressure model takes."""

    surface_threshold: Annotated[float, Field(gt=0, lt=1)] = 0.97  #: beta
    #: alpha: fluid P <- (1 - alpha) P + alpha * kernel average of the neighbours' P (docs/method.md);
    #: 0 is the report's method; below 1, since the average alone leaves particle-pair modes unresisted
    smoothing: Annotated[float, Field(ge=0, lt=1)] = 0.0


class PressureModel(Model):
    def __init__(self, cfg, ctx: Context):
        super().__init__(cfg, ctx)
        self.n0 = ctx.c_density.n0
        self.rho = ctx.rho
        self.c = ctx.sound_speed
        self.beta = cfg.surface_threshold
        self.smoothing = cfg.smoothing

    def _params(self, scale, n_fs, n_inf) -> PressureParams:
        return PressureParams(pressure_model=self.code, pressure_scale=float(scale), pressure_n0=float(self.n0),
                              pressure_n_surface=float(self.beta * self.n0), pressure_n_fs=float(n_fs),
                              pressure_n_inf=float(n_inf), pressure_smoothing=float(self.smoothing))

    def params(self) -> PressureParams:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def bulk_modulus(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate(self, n: np.ndarray) -> np.ndarray:
        """``pressure_of`` on arrays (Pa): the law, 0 on the free surface n < beta n0."""
        return self._apply(n, True)

    def _apply(self, n, surface: bool) -> np.ndarray:
        n = np.asarray(n, dtype=np.float64)
        out = np.zeros(n.size)
        _apply(n.reshape(-1), self.code, self.params(), out, surface)
        return out.reshape(n.shape)

    def state(self, n: np.ndarray) -> np.ndarray:
        """The equation of state alone (``state_pressure``: no free-surface cut), on arrays (Pa)."""
        return self._apply(n, False)

    def describe(self) -> dict:
        return {"model": self.name, "bulk_modulus_Pa": self.bulk_modulus}

    def number_density_at(self, p: np.ndarray) -> np.ndarray:
        """The number density whose pressure (``state_pressure``) is ``p`` (Pa, >= 0), by
        bisection on the monotone equation of state between 0.5 n0 and 2 n0 (for P = 0 the largest
        such n: the zero of the unclipped law, n0 (linear) or n_fs (hyperbolic)): the initial state
        of the ``continuity`` density model."""
        p = np.asarray(p, dtype=np.float64)
        lo = np.full(p.shape, 0.5 * self.n0)
        hi = np.full(p.shape, 2.0 * self.n0)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            below = self.state(mid) <= p
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return hi


@PRESSURE_MODELS.register
class LinearPressure(PressureModel):
    """Linear equation of state (eq 12): ``P = rho c^2 (n*/n0 - 1)``, clipped at 0.

    ``rho`` (kg/m^3) is the fluid density and ``c`` (m/s) the numerical sound speed."""

    name = "linear"
    code = LINEAR

    class Config(PressureConfig):
        model: Literal["linear"] = "linear"

    def params(self):
        return self._params(self.rho * self.c**2, 0.0, 0.0)

    @property
    def bulk_modulus(self):
        return self.rho * self.c**2


@PRESSURE_MODELS.register
class HyperbolicPressure(PressureModel):
    """The report's pressure function (eq 18) with ``n_inf = n0 (1 + Delta)``:

    - ``n < n0``:  ``P = A ((n_inf - n_fs) / (n_inf - n) - 1)`` (a hyperbola, zero at ``n_fs``),
    - ``n >= n0``: ``P = A n0 (n_inf - n_fs) / (n_inf - n0)^2 (n/n0 - 1) + P0`` (a line),

    with ``A = P0 / ((1 - n_fs/n_inf)(1 + Delta)/Delta - 1)``; both branches equal P0 at n0 and have
    the same slope there (C1). Below ``n_fs`` the hyperbola is negative and is clipped to 0.

    Parameters (case keys under ``[pressure]``): ``delta`` (Delta), ``reference_pressure`` (P0, Pa),
    ``zero_pressure_ratio`` (n_fs / n0). The report gives no values for P0 and n_fs; emps's defaults
    and their reasons are in ``docs/method.md`` (section "Pressure").
    """

    name = "hyperbolic"
    code = HYPERBOLIC

    class Config(PressureConfig):
        model: Literal["hyperbolic"] = "hyperbolic"
        delta: Annotated[float, Field(gt=0, le=5)] = 0.25  #: Delta of eq 18
        reference_pressure: Annotated[float, Field(ge=0)] | None = None  #: P0 of eq 18, Pa (default: see docs)
        zero_pressure_ratio: Annotated[float, Field(gt=0, lt=1)] = 0.99  #: n_fs / n0 (docs/method.md)

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        n0, rho, c = self.n0, self.rho, self.c
        self.delta = cfg.delta
        f = cfg.zero_pressure_ratio
        self.n_fs = f * n0
        self.n_inf = n0 * (1.0 + self.delta)
        if cfg.reference_pressure is not None:
            self.p0 = cfg.reference_pressure
        else:
            # slope at n0 equal to rho c^2: P0 = rho c^2 (1 - f) Delta / (1 + Delta - f)
            self.p0 = rho * c**2 * (1.0 - f) * self.delta / (1.0 + self.delta - f)
        self.a = self.p0 / ((1.0 - self.n_fs / self.n_inf) * (1.0 + self.delta) / self.delta - 1.0)

    def params(self):
        return self._params(self.a, self.n_fs, self.n_inf)

    @property
    def slope_at_n0(self):
        """dP/dn at n0 (Pa per unit of n)."""
        return self.a * (self.n_inf - self.n_fs) / (self.n_inf - self.n0) ** 2

    @property
    def bulk_modulus(self):
        return self.slope_at_n0 * self.n0

    def describe(self):
        return {**super().describe(), "delta": self.delta, "reference_pressure_Pa": self.p0,
                "zero_pressure_ratio": self.n_fs / self.n0}


@njit(inline="always", cache=True)
def state_pressure(n, code, prm):
    """The equation of state alone: pressure (Pa) at number density n (eq 12 or eq 18), clipped
    at 0; ``code`` the model's, ``prm`` its ``PressureParams`` (or any record with the same
    names: the step's ``StepParams``)."""
    n0 = prm.pressure_n0
    if code == LINEAR:
        p = prm.pressure_scale * (n / n0 - 1.0)
    else:
        a, n_fs, n_inf = prm.pressure_scale, prm.pressure_n_fs, prm.pressure_n_inf
        if n < n0:
            p = a * ((n_inf - n_fs) / (n_inf - n) - 1.0)
        else:
            p = (a * n0 * (n_inf - n_fs) / ((n_inf - n0) * (n_inf - n0)) * (n / n0 - 1.0)
                 + a * ((n_inf - n_fs) / (n_inf - n0) - 1.0))
    return p if p > 0.0 else 0.0


@njit(inline="always", cache=True)
def pressure_of(n, code, prm):
    """Pressure (Pa) of one particle of number density n: 0 on the free surface, ``n < beta n0``,
    else ``state_pressure``."""
    if n < prm.pressure_n_surface:  # free surface: n* < beta n0
        return 0.0
    return state_pressure(n, code, prm)


@njit(cache=True)
def _apply(n, code, prm, out, surface):
    """``out[i] = pressure_of(n[i])`` (with the free-surface cut) or ``state_pressure(n[i])`` (Pa),
    serially (``PressureModel.evaluate``, ``PressureModel.state``)."""
    for i in range(n.size):
        out[i] = pressure_of(n[i], code, prm) if surface else state_pressure(n[i], code, prm)


def make_pressure_model(cfg, n0: float, rho: float, c: float) -> PressureModel:
    """The pressure model of the section ``cfg`` for n0, rho (kg/m^3) and the case's sound speed
    c (m/s) alone (tests, tools; a run builds it in ``RunParameters.from_case``)."""
    from emps.physics.kernel import LatticeConstants

    c_n = LatticeConstants(0.0, 0, n0, 0.0, 0.0)
    ctx = Context(0, 0.0, rho, c, 0.0, (0.0, 0.0, 0.0), c_n, c_n, c_n, 0.0)
    return PRESSURE_MODELS.build(cfg, ctx)
