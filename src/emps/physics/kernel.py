"""The E-MPS weight function and its lattice constants.

Notation used throughout emps (SI units):

- ``l0`` (m): initial particle spacing, the lattice constant of the initial particle arrangement.
- ``re`` (m): effective radius of a weight function; emps keeps one radius per operator
  (number density, gradient, Laplacian), each given in the case file as a multiple of ``l0``.
- ``d``: space dimension, 2 or 3.
- ``n0`` (-): initial particle number density, eq 5 evaluated on a perfect lattice of spacing ``l0``
  (interior particle, full neighbourhood).
- ``lambda0`` (m^2): the Laplacian normalisation of eq 9, ``sum w r^2 / sum w`` on the same lattice.

The report writes eq 9 as a ratio of volume integrals; emps evaluates it, as classic MPS codes do, as
the discrete lattice sum, which makes the standard Laplacian exact for quadratic fields on the lattice.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit


def _weight(inv_r, re):
    return re * inv_r - 1.0


#: eq 4, ``w(r) = re/r - 1`` (dimensionless; re in m), given the inverse distance ``inv_r = 1/r``
#: (1/m), inside the support ``0 < r < re``: callers mask it with ``in_support`` (a select, not a
#: branch, so that the pair loops vectorise). The inverse is what the pair loops have at hand for
#: one division: ``sqrt(1/r^2)``, whose ``1/r^2`` the gradient (eq 7) needs as well. Compiled
#: (inlined) for the passes; ``weight_np`` is the same formula on arrays.
weight = njit(inline="always", cache=True)(_weight)
weight_np = _weight


@njit(inline="always", cache=True)
def in_support(r2, re2):
    """Is a pair at squared distance ``r2`` (m^2) inside the support ``0 < r < re`` (``re2`` = re^2)?"""
    return (r2 < re2) & (r2 > 0.0)


def lattice_offsets(radius: float, dim: int) -> np.ndarray:
    """Offsets (m, shape ``[k, dim]``) of the perfect square/cubic lattice points of unit spacing
    with ``0 < |x| < radius`` (radius in lattice units)."""
    m = int(math.ceil(radius))
    pts = np.array(list(itertools.product(range(-m, m + 1), repeat=dim)), dtype=np.float64)
    r = np.sqrt((pts**2).sum(axis=1))
    return pts[(r > 0) & (r < radius)]


@dataclass(frozen=True)
class LatticeConstants:
    """Constants of one weight radius on the perfect lattice, in units of l0 (lambda0 in l0^2)."""

    radius: float  #: re / l0
    dim: int
    n0: float  #: eq 5 on the lattice, sum of w over the neighbours of an interior point
    lambda0: float  #: eq 9 on the lattice, in units of l0^2
    inv_r_sum: float  #: sum of re/r over the lattice (l0 = 1), used by the higher-order Laplacian

    @classmethod
    def compute(cls, radius: float, dim: int) -> LatticeConstants:
        pts = lattice_offsets(radius, dim)
        r = np.sqrt((pts**2).sum(axis=1))
        w = weight_np(1.0 / r, radius)
        n0 = float(w.sum())
        return cls(radius, dim, n0, float((w * r**2).sum() / n0), float((radius / r).sum()))


def initial_number_density(radius: float, dim: int) -> float:
    """n0 for ``re = radius * l0`` in ``dim`` dimensions (dimensionless; independent of l0)."""
    return LatticeConstants.compute(radius, dim).n0


def laplacian_lambda(radius: float, dim: int, l0: float) -> float:
    """lambda0 of eq 9 in m^2 for ``re = radius * l0``."""
    return LatticeConstants.compute(radius, dim).lambda0 * l0 * l0
