"""Gradient and Laplacian models on exact fields at an interior lattice point, in 2D and 3D.

On a perfect lattice the lattice sums make ``sum`` and ``min`` exact for linear fields, and both
Laplacians (with the lattice normalisation) exact for quadratic fields; the remaining error is
rounding, so tolerances are a few hundred ulps of the field's magnitude."""

import numpy as np
import pytest

from emps.physics.kernel import LatticeConstants
from emps.physics.operators import (GRADIENT_MODELS, LAPLACIAN_MODELS, laplacian, laplacian_coefficient, minimum_pressure,
                            pressure_gradient)

RADII = [(2, 3.5), (2, 2.1), (3, 2.1), (3, 3.5)]
ROUNDING = 1e-11


def _grad(x, kind, off, nbr, p, radius, model, dim):
    pmin = np.zeros(len(x))
    minimum_pressure(x, kind, p, off, nbr, radius, pmin)
    out = np.zeros_like(x)
    n0 = LatticeConstants.compute(radius, dim).n0
    pressure_gradient(x, kind, p, pmin, off, nbr, radius, dim / n0, GRADIENT_MODELS[model], len(x), out)
    return out


def _lap(x, kind, off, nbr, u, radius, model, dim, l0=1.0):
    c = LatticeConstants.compute(radius, dim)
    coef = laplacian_coefficient(LAPLACIAN_MODELS[model], c, dim, l0)  # the coefficient the solver uses
    out = np.zeros_like(x)
    laplacian(x, kind, u, off, nbr, radius * l0, coef, LAPLACIAN_MODELS[model], len(x), out)
    return out


@pytest.mark.parametrize("dim,radius", RADII)
@pytest.mark.parametrize("model", ["sum", "min"])
def test_gradient_exact_for_linear_field(make_lattice, dim, radius, model):
    x, kind, off, nbr, c = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius)
    a = np.array([3.0, -2.0, 0.5][:dim])
    p = 1000.0 + x @ a  # positive everywhere, as pressures are
    g = _grad(x, kind, off, nbr, p, radius, model, dim)
    np.testing.assert_allclose(g[c], a, atol=ROUNDING * 1000)


@pytest.mark.parametrize("dim,radius", RADII)
def test_cmps_gives_zero_for_linear_field_on_lattice(make_lattice, dim, radius):
    """Eq 13 subtracts the neighbour minima of both particles; on a lattice P_min_j - P_min_i
    equals P_j - P_i, so the pair factor is constant and the sum vanishes: CMPS is not consistent
    for a linear field (documented in docs/method.md); it only acts through particle disorder."""
    x, kind, off, nbr, c = make_lattice(dim, 3 * int(np.ceil(radius)), radius)
    a = np.array([3.0, -2.0, 0.5][:dim])
    p = 1000.0 + x @ a
    g = _grad(x, kind, off, nbr, p, radius, "cmps", dim)
    np.testing.assert_allclose(g[c], 0.0, atol=ROUNDING * 1000)


@pytest.mark.parametrize("model", ["sum", "cmps"])
def test_antisymmetric_models_conserve_momentum(make_lattice, model):
    """sum and cmps pair terms are antisymmetric: over a closed set of particles whose lists are
    all mutual, the pressure forces add up to zero (to rounding), even on a disordered cloud."""
    x, kind, off, nbr, _ = make_lattice(2, 5, 3.5, jitter=0.2)
    p = np.random.default_rng(1).uniform(0, 5000, len(x))
    g = _grad(x, kind, off, nbr, p, 3.5, model, 2)
    assert np.abs(g.sum(axis=0)).max() < 1e-9 * np.abs(g).max() * len(x)


def test_min_model_is_not_antisymmetric(make_lattice):
    # the test above can fail: the min model does not conserve momentum on a random field
    x, kind, off, nbr, _ = make_lattice(2, 5, 3.5, jitter=0.2)
    p = np.random.default_rng(1).uniform(0, 5000, len(x))
    g = _grad(x, kind, off, nbr, p, 3.5, "min", 2)
    assert np.abs(g.sum(axis=0)).max() > 1e-3 * np.abs(g).max()


@pytest.mark.parametrize("dim,radius", RADII)
@pytest.mark.parametrize("model", list(LAPLACIAN_MODELS))
@pytest.mark.parametrize("l0", [1.0, 0.012])
def test_laplacian_exact_for_quadratic_field(make_lattice, dim, radius, model, l0):
    """Exact at any spacing, with the coefficient the solver computes: a first version scaled the
    higher-order model's coefficient by 1/l0^2 twice (its weight re / r^3 already carries it), so
    at l0 = 0.012 m its viscosity was 6944 times too large; on the unit lattice that cannot show."""
    x, kind, off, nbr, c = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius, l0=l0)
    # u_k = sum_l A_kl x_l^2 + x_0 x_1 + linear: Laplacian 2 sum_l A_kl
    rng = np.random.default_rng(0)
    A = rng.uniform(-1, 1, (dim, dim))
    u = (x**2) @ A.T + (x[:, 0] * x[:, 1])[:, None] + x @ rng.uniform(-1, 1, (dim, dim))
    lap = _lap(x, kind, off, nbr, np.ascontiguousarray(u), radius, model, dim, l0)
    np.testing.assert_allclose(lap[c], 2 * A.sum(axis=1), atol=ROUNDING * 100)


def test_report_higher_order_coefficient_is_off_on_the_lattice():
    """The report's eq 17 coefficient (5 - d) re / n0 overestimates the Laplacian of |x|^2 on the
    2D lattice at re = 3.5 l0 by 79 %; emps normalises by the lattice sum instead."""
    c = LatticeConstants.compute(3.5, 2)
    ratio = (5 - 2) / c.n0 * c.inv_r_sum / (2 * 2)
    assert ratio == pytest.approx(1.7928, abs=1e-4)


@pytest.mark.parametrize("dim,radius", RADII)
def test_pressure_smoothing_keeps_hydrostatic_field_and_damps_a_spike(make_lattice, dim, radius):
    """``smooth_pressure`` carries each neighbour's pressure to x_i with rho g . (x_j - x_i), so a
    hydrostatic field P = rho |g| (h - y) is a fixed point at every particle, edge ones included
    (each term of the average equals P_i). A spike delta on one particle keeps (1 - alpha) delta
    there and gives each neighbour j the share alpha delta w_jc / sum_k w_jk. Rounding only."""
    from emps.physics.kernel import weight
    from emps.physics.operators import smooth_pressure

    x, kind, off, nbr, c = make_lattice(dim, 4, radius)
    rho, alpha = 1000.0, 0.5
    g = np.zeros(dim)
    g[-1] = -9.81
    p0 = rho * 9.81 * (10.0 - x[:, -1])
    p = p0.copy()
    smooth_pressure(x, kind, p, off, nbr, radius, rho, g, 0.5, len(x), alpha, np.zeros(len(x)))
    np.testing.assert_allclose(p, p0, rtol=ROUNDING, atol=0)

    delta = 5000.0
    p = p0.copy()
    p[c] += delta
    smooth_pressure(x, kind, p, off, nbr, radius, rho, g, 0.5, len(x), alpha, np.zeros(len(x)))
    assert p[c] - p0[c] == pytest.approx((1 - alpha) * delta, rel=ROUNDING)
    for j in nbr[off[c]:off[c + 1]]:
        nj = nbr[off[j]:off[j + 1]]
        w = np.array([weight(max(np.linalg.norm(x[k] - x[j]), 0.5), radius) for k in nj])
        share = alpha * delta * w[list(nj).index(c)] / w.sum()
        assert p[j] - p0[j] == pytest.approx(share, rel=1e-9)
