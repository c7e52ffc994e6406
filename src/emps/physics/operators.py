"""The discrete E-MPS operators of one particle: number density (eq 5), Laplacian (eq 8, eq 14-17)
and pressure gradient (eq 7, ``min``, eq 13), each as a small inlined *row function* that sums the
pair terms of particle ``i`` over its neighbour list. The compiled passes (``emps.stepper.passes``)
are thin loops over particles that call them; nothing else computes these sums.

Conventions (notation: ``emps.physics``): ``D`` is the dimension, a compile-time constant at every
call site (the 3D branch costs nothing in 2D); ``X``, ``U`` ``[D, n]`` positions (m) and velocities
(m/s), ``P`` ``[n]`` pressures (Pa); the neighbours of ``i`` are ``nbr[a:b]`` (``emps.neighbours``);
``re`` (m) is the operator's radius and ``re2 = re^2``; pairs at ``r = 0`` or ``r >= re`` add
nothing. The sums are *unscaled*: the caller multiplies by the model's coefficient
(``laplacian_coefficient``, ``d / n0`` for the gradient), so that a wall model's terms can be
added to the sum first (``emps.walls``).

The gradient and Laplacian models are classes (``emps.physics.model``) in the registries
``GRADIENT_MODELS`` and ``LAPLACIAN_MODELS``, each with its case section ``Config`` and its
constants (``GradientParams``, ``LaplacianParams``: ``prm.gradient_coef``, ``prm.laplacian_coef``); the row
functions branch on the model's code, a constant of the run (the branch is hoisted out of the
loops). Adding a model is its class and its branch in the pair factor (``gradient_pair``) or
weight (``laplacian_weight``, ``laplacian_coefficient``), all here; the tests run over the
registries.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

from numba import njit

from emps.physics.kernel import in_support, weight
from emps.physics.model import Family, Model, Section
from emps.physics.pairs import offset

#: gradient models (case key ``gradient.model``): eq 7, the classic ``min`` form, CMPS (eq 13)
GRADIENT_MODELS = Family("gradient", default="sum")
GRAD_SUM, GRAD_MIN, GRAD_CMPS = 0, 1, 2
#: Laplacian models (case key ``laplacian.model``): eq 8, the higher-order model (eq 14-17)
LAPLACIAN_MODELS = Family("Laplacian", default="standard")
LAP_STANDARD, LAP_HIGHER = 0, 1

KW = dict(cache=True, fastmath={"reassoc", "nsz", "contract"}, error_model="numpy")


class GradientParams(NamedTuple):
    """The constants of a gradient model in the step (``prm.gradient_coef``)."""

    gradient_model: int = -1  #: the model's ``code``
    gradient_coef: float = 0.0  #: d / n0 (eq 7, n0 of the gradient's radius)


class LaplacianParams(NamedTuple):
    """The constants of a Laplacian model in the step (``prm.laplacian_coef``)."""

    laplacian_model: int = -1  #: the model's ``code``
    laplacian_coef: float = 0.0  #: the factor of the sum (eq 8 / 17, ``laplacian_coefficient``)


class GradientModel(Model):
    #: does the model read the neighbourhood minimum of P (so wall rows list wall neighbours)?
    uses_minimum = True

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        self.coef = ctx.dim / ctx.c_gradient.n0

    def params(self):
        return GradientParams(gradient_model=self.code, gradient_coef=float(self.coef))


@GRADIENT_MODELS.register
class SumGradient(GradientModel):
    """Eq 7: (P_i + P_j)."""

    name = "sum"
    code = GRAD_SUM
    uses_minimum = False

    class Config(Section):
        model: Literal["sum"] = "sum"


@GRADIENT_MODELS.register
class MinGradient(GradientModel):
    """The classic form: (P_j - P_min,i)."""

    name = "min"
    code = GRAD_MIN

    class Config(Section):
        model: Literal["min"] = "min"


@GRADIENT_MODELS.register
class CmpsGradient(GradientModel):
    """CMPS, eq 13: (P_i + P_j) - (P_min,i + P_min,j)."""

    name = "cmps"
    code = GRAD_CMPS

    class Config(Section):
        model: Literal["cmps"] = "cmps"


class LaplacianModel(Model):
    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        self.coef = laplacian_coefficient(self.code, ctx.c_laplacian, ctx.dim, ctx.l0)

    def params(self):
        return LaplacianParams(laplacian_model=self.code, laplacian_coef=float(self.coef))


@LAPLACIAN_MODELS.register
class StandardLaplacian(LaplacianModel):
    """Eq 8: 2d / (n0 lambda0) sum w (phi_j - phi_i)."""

    name = "standard"
    code = LAP_STANDARD

    class Config(Section):
        model: Literal["standard"] = "standard"


@LAPLACIAN_MODELS.register
class HigherOrderLaplacian(LaplacianModel):
    """The higher-order model (eq 14-17)."""

    name = "higher-order"
    code = LAP_HIGHER

    class Config(Section):
        model: Literal["higher-order"] = "higher-order"


def laplacian_coefficient(model: int, constants, d: int, l0: float) -> float:
    """The factor in front of the Laplacian's sum (1/m^2 times the sum's own units): eq 8,
    2d / (n0 lambda0) with lambda0 in m^2 (the weight w is dimensionless); the higher-order model,
    2d / sum_lattice(re/r), dimensionless, since its weight re / r^3 already carries 1/m^2.
    ``constants``: ``kernel.LatticeConstants`` (lattice sums in units of l0)."""
    if model == LAP_STANDARD:
        return 2 * d / (constants.n0 * constants.lambda0 * l0 * l0)
    return 2 * d / constants.inv_r_sum


@njit(inline="always", **KW)
def laplacian_weight(model, r2, re):
    """Weight of ``(phi_j - phi_i)`` in the Laplacian: ``w(r)`` (eq 8, dimensionless) or
    ``re / r^3`` (higher-order model, eq 17, 1/m^2), at squared distance r2 (m^2), unmasked."""
    if model == LAP_STANDARD:
        return weight(math.sqrt(1.0 / r2), re)
    r = math.sqrt(r2)
    return re / (r * r * r)


@njit(inline="always", **KW)
def gradient_pair(model, p_i, p_j, pmin_i, pmin_j):
    """Pressure factor (Pa) of the pair term of eq 7 (``sum``: P_i + P_j), the classic ``min``
    form (P_j - P_min,i) or CMPS, eq 13 ((P_i + P_j) - (P_min,i + P_min,j))."""
    if model == GRAD_SUM:
        return p_i + p_j
    if model == GRAD_MIN:
        return p_j - pmin_i
    return (p_i + p_j) - (pmin_i + pmin_j)


@njit(inline="always", **KW)
def density_row(D, i, X, nbr, a, b, re, re2, c2):
    """Eq 5, ``n_i = sum_j w(r_ij)`` over ``nbr[a:b]`` (dimensionless), and the number of
    neighbours closer than the collision distance (``c2`` its square, m^2)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    s = 0.0
    close = 0
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        w = weight(math.sqrt(1.0 / r2), re)
        s += w if in_support(r2, re2) else 0.0
        close += 1 if in_support(r2, c2) else 0
    return s, close


@njit(inline="always", **KW)
def laplacian_row(D, model, i, X, U, nbr, a, b_fluid, b, re, re2):
    """Unscaled Laplacian of u at particle i (eq 8 / eq 17): ``sum_j g(r_ij) (u_j - u_i)`` over
    the fluid neighbours ``nbr[a:b_fluid]`` and the wall neighbours ``nbr[b_fluid:b]`` (at rest,
    or moving with their part: ``walls.motion``). Returns the three components (m/s, times the
    weight's units; the third is 0 in 2D)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    s0 = s1 = s2 = 0.0
    for q in range(a, b_fluid):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        g = laplacian_weight(model, r2, re)
        g = g if in_support(r2, re2) else 0.0
        s0 += g * (U[0, j] - u0)
        s1 += g * (U[1, j] - u1)
        if D > 2:
            s2 += g * (U[2, j] - u2)
    # wall particles: sum g u_j - u_i sum g (u_j is 0 at rest: the sum then adds exact zeros)
    sg = 0.0
    for q in range(b_fluid, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        g = laplacian_weight(model, r2, re)
        g = g if in_support(r2, re2) else 0.0
        sg += g
        s0 += g * U[0, j]
        s1 += g * U[1, j]
        if D > 2:
            s2 += g * U[2, j]
    s0 -= sg * u0
    s1 -= sg * u1
    s2 -= sg * u2
    return s0, s1, s2


@njit(inline="always", **KW)
def gradient_row(D, model, i, X, P, pmin, nbr, a, b, re, re2):
    """Unscaled pressure gradient at particle i (eq 7 / min / eq 13):
    ``sum_j f_ij x_ij w(r_ij) / r_ij^2`` over the pressure carriers ``nbr[a:b]`` (Pa/m times
    m^... : the caller scales by ``d / n0``); ``pmin`` the neighbourhood minimum of P (``min``,
    ``cmps``)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    pi = P[i]
    pmi = pmin[i] if model != GRAD_SUM else 0.0
    s0 = s1 = s2 = 0.0
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        pmj = pmin[j] if model == GRAD_CMPS else 0.0
        ir2 = 1.0 / r2
        f = gradient_pair(model, pi, P[j], pmi, pmj) * weight(math.sqrt(ir2), re) * ir2  # f w(r) / r^2
        f = f if in_support(r2, re2) else 0.0
        s0 += f * d0
        s1 += f * d1
        if D > 2:
            s2 += f * d2
    return s0, s1, s2


@njit(inline="always", **KW)
def minimum_row(D, i, X, P, nbr, a, b, re2):
    """``min(P_i, min_j P_j)`` (Pa) over the neighbours ``nbr[a:b]`` closer than ``re``: the
    ``P_min`` of the ``min`` and ``cmps`` gradients."""
    m = P[i]
    for q in range(a, b):
        j = nbr[q]
        r2 = 0.0
        for k in range(D):
            dk = X[k, j] - X[k, i]
            r2 += dk * dk
        if r2 < re2 and P[j] < m:
            m = P[j]
    return m
