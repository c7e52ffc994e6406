"""Number-density models (case section ``[density]``): how a particle's number density is known.


- ``summation`` (the report's E-MPS): n*_i = sum_j w(r_ij) at x* (eq 5), recomputed every step;
- ``continuity``: n_i is a state variable that evolves by the continuity equation written with
  the MPS divergence, plus a density-diffusion term (Molteni & Colagrossi 2009; as in the
  enhanced weakly-compressible MPS of Jandaghian & Shakibaeinia 2020) with the hydrostatic
  correction of Fourtakas et al. (2019)::

      dn_i/dt = -n_i (div u)_i + delta l0 c  lap( n - n^H )_i
      (div u)_i = d/n0 sum_j (u_j - u_i) . (x_j - x_i) / r_ij^2 w(r_ij)          (all particles)
      lap(n - n^H)_i = 2d/(n0 lambda0) sum_j [(n_j - n_i) - (n^H_j - n^H_i)] w(r_ij)  (fluid only)
      n^H_j - n^H_i = n0 rho g . (x_j - x_i) / K                                  (K: bulk modulus)

  ``delta`` is ``density.diffusion`` (0.1 as in delta-SPH, whose term is delta h c0 lap rho),
  ``c`` the run's sound speed, all sums within ``re`` of the number density. n^H is the
  number density of a fluid at rest under gravity, so the diffusion leaves a hydrostatic field
  exactly as it is (tested). n is advanced with u* at x* (the positions and velocities of the
  predictor), the same state at which the summation model samples n*: n^{k+1} = n^k + dt dn/dt.
  The pressure is the pressure model's P(n^{k+1}) (``emps.physics.pressure``).

A model is a class (``emps.physics.model``): its section ``Config``, its constants in
``NumberDensityParams`` (``prm.density_diffusion_coef``, ...), its registry entry ``@DENSITY_MODELS.register``;
its sums are ``density_terms_row`` (continuity) or ``operators.density_row`` (summation), its
branch is in the ``density`` pass. The continuity model's initial state is
``hydrostatic.hydrostatic_pressure`` turned into n by the pressure model. Notation: ``emps.physics``.
"""

from __future__ import annotations

from typing import Annotated, Literal, NamedTuple

from numba import njit
from pydantic import Field

from emps.physics.kernel import in_support
from emps.physics.model import Family, Model, Section
from emps.physics.pairs import masked_pair

DENSITY_MODELS = Family("density", default="summation")
DENSITY_SUMMATION, DENSITY_CONTINUITY = 0, 1

KW = dict(cache=True, fastmath={"reassoc", "nsz", "contract"}, error_model="numpy")


class NumberDensityParams(NamedTuple):
    """The constants of a density model in the step, by the names the step's ``StepParams`` has
    them under (``prm.density_diffusion_coef``; 0 for ``summation``)."""

    density_model: int = -1  #: the model's ``code``
    density_divergence_coef: float = 0.0  #: d / n0 of the divergence
    density_diffusion_coef: float = 0.0  #: 1/s, delta l0 c 2d / (n0 lambda0 l0^2) of the density diffusion
    density_hn0: float = 0.0  #: 1/m, n0 rho g / K by component: the hydrostatic gradient of n
    density_hn1: float = 0.0
    density_hn2: float = 0.0


@DENSITY_MODELS.register
class SummationDensity(Model):
    """n*_i = sum_j w(r_ij) at x* (eq 5), every step."""

    name = "summation"
    code = DENSITY_SUMMATION

    class Config(Section):
        model: Literal["summation"] = "summation"

    def params(self):
        return NumberDensityParams(density_model=self.code)


@DENSITY_MODELS.register
class ContinuityDensity(Model):
    """n by the continuity equation with density diffusion (the module's docstring)."""

    name = "continuity"
    code = DENSITY_CONTINUITY

    class Config(Section):
        model: Literal["continuity"] = "continuity"
        diffusion: Annotated[float, Field(ge=0, le=1)] = 0.1  #: delta of the diffusion term

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        d, l0, c_n = ctx.dim, ctx.l0, ctx.c_density
        self.divergence_coef = d / c_n.n0
        self.diffusion_coef = cfg.diffusion * l0 * ctx.sound_speed * 2 * d / (c_n.n0 * c_n.lambda0 * l0 * l0)
        self.hydrostatic_n = tuple(c_n.n0 * ctx.rho * gk / ctx.bulk_modulus for gk in ctx.gravity)

    def params(self):
        h = self.hydrostatic_n
        return NumberDensityParams(density_model=self.code, density_divergence_coef=float(self.divergence_coef),
                                   density_diffusion_coef=float(self.diffusion_coef), density_hn0=float(h[0]),
                                   density_hn1=float(h[1]), density_hn2=float(h[2]))


@njit(inline="always", **KW)
def density_terms_row(D, i, X, U, N, nbr, a, b_fluid, b, re, re2, c2, h0, h1, h2):
    """The sums of particle i over ``nbr[a:b]`` (fluid ``nbr[a:b_fluid]``) within ``re`` in one
    loop: (n* = sum w, the number of neighbours closer than the collision distance (``c2`` its
    square), |sum (x_i - x_j)/r w|^2, sum (u_j - u_i).(x_j - x_i)/r^2 w (1/s), the fluid's
    sum [(N_j - N_i) - h.(x_j - x_i)] w). ``h = n0 rho g / K`` by component (1/m) is the
    hydrostatic number-density gradient of the diffusion's correction."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    ni = N[i]
    s = 0.0
    close = 0
    f0 = f1 = f2 = 0.0
    div = 0.0
    dif = 0.0
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2, inv_r, w = masked_pair(D, X, j, x0, x1, x2, re, re2)
        s += w
        close += 1 if in_support(r2, c2) else 0
        wr = w * inv_r
        f0 -= wr * d0
        f1 -= wr * d1
        vr = (U[0, j] - u0) * d0 + (U[1, j] - u1) * d1
        if D > 2:
            f2 -= wr * d2
            vr += (U[2, j] - u2) * d2
        div += vr * w * inv_r * inv_r
        if q < b_fluid:
            hd = h0 * d0 + h1 * d1
            if D > 2:
                hd += h2 * d2
            dif += w * ((N[j] - ni) - hd)
    return s, close, f0 * f0 + f1 * f1 + f2 * f2, div, dif
