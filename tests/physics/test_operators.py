"""The production row functions (``emps.physics.operators``, ``emps.physics.pairs``) on exact fields
at an interior lattice point, in 2D and 3D, called through small compiled wrappers with the
brute-force lists of conftest (every j != i within the radius, in the engine's flat form).

On a perfect lattice the lattice sums make ``sum`` and ``min`` exact for linear fields, and both
Laplacians (with the lattice normalisation) exact for quadratic fields; the remaining error is
rounding, so tolerances are a few hundred ulps of the field's magnitude."""

import numpy as np
import pytest
from numba import njit

from emps.physics.carried import carried_average, smoothed_pressure
from emps.physics.collision import collision_row
from emps.physics.kernel import LatticeConstants
from emps.physics.operators import (
    GRADIENT_MODELS,
    LAPLACIAN_MODELS,
    density_row,
    gradient_row,
    laplacian_coefficient,
    laplacian_row,
    minimum_row,
)

RADII = [(2, 3.5), (2, 2.1), (3, 2.1), (3, 3.5)]
ROUNDING = 1e-11


# -- compiled wrappers: D must be a compile-time constant of the row functions ------------------------
@njit(cache=True)
def _density_all(X, nbr, off, re, c):
    n = X.shape[1]
    out = np.zeros(n)
    close = np.zeros(n, np.int64)
    for i in range(n):
        if X.shape[0] == 2:
            s, k = density_row(2, i, X, nbr, off[i], off[i + 1], re, re * re, c * c)
        else:
            s, k = density_row(3, i, X, nbr, off[i], off[i + 1], re, re * re, c * c)
        out[i] = s
        close[i] = k
    return out, close


@njit(cache=True)
def _pmin_all(X, P, nbr, off, re):
    out = np.empty(X.shape[1])
    for i in range(X.shape[1]):
        if X.shape[0] == 2:
            out[i] = minimum_row(2, i, X, P, nbr, off[i], off[i + 1], re * re)
        else:
            out[i] = minimum_row(3, i, X, P, nbr, off[i], off[i + 1], re * re)
    return out


@njit(cache=True)
def _gradient_all(X, P, pmin, nbr, off, re, model):
    D, n = X.shape
    out = np.zeros((D, n))
    for i in range(n):
        if D == 2:
            s0, s1, s2 = gradient_row(2, model, i, X, P, pmin, nbr, off[i], off[i + 1], re, re * re)
        else:
            s0, s1, s2 = gradient_row(3, model, i, X, P, pmin, nbr, off[i], off[i + 1], re, re * re)
        out[0, i] = s0
        out[1, i] = s1
        if D > 2:
            out[2, i] = s2
    return out


@njit(cache=True)
def _laplacian_rows(X, U, nbr, a, bf, b, rows, re, model):
    D = X.shape[0]
    out = np.zeros((D, rows.shape[0]))
    for r in range(rows.shape[0]):
        i = rows[r]
        if D == 2:
            s0, s1, s2 = laplacian_row(2, model, i, X, U, nbr, a[i], bf[i], b[i], re, re * re)
        else:
            s0, s1, s2 = laplacian_row(3, model, i, X, U, nbr, a[i], bf[i], b[i], re, re * re)
        out[0, r] = s0
        out[1, r] = s1
        if D > 2:
            out[2, r] = s2
    return out


@njit(cache=True)
def _smooth_all(X, P, nbr, off, re, rho, g0, g1, g2, floor, alpha):
    n = X.shape[1]
    out = np.empty(n)
    for i in range(n):
        if X.shape[0] == 2:
            out[i] = smoothed_pressure(2, i, X, P, nbr, off[i], off[i + 1], re, re * re, rho, g0, g1, g2, floor, alpha)
        else:
            out[i] = smoothed_pressure(3, i, X, P, nbr, off[i], off[i + 1], re, re * re, rho, g0, g1, g2, floor, alpha)
    return out


@njit(cache=True)
def _carried_rows(X, P, nbr, off, rows, re, rho, g0, g1, g2, floor):
    out = np.empty(rows.shape[0])
    for r in range(rows.shape[0]):
        i = rows[r]
        if X.shape[0] == 2:
            out[r] = carried_average(2, i, X, P, nbr, off[i], off[i + 1], re, re * re, rho, g0, g1, g2, floor)
        else:
            out[r] = carried_average(3, i, X, P, nbr, off[i], off[i + 1], re, re * re, rho, g0, g1, g2, floor)
    return out


@njit(cache=True)
def _collision_all(X, U, nbr, a, bf, b, c, e):
    D, n = X.shape
    du = np.zeros((D, n))
    hit = np.zeros(n, np.bool_)
    for i in range(n):
        if D == 2:
            d0, d1, d2, h = collision_row(2, i, X, U, nbr, a[i], bf[i], b[i], c * c, e)
        else:
            d0, d1, d2, h = collision_row(3, i, X, U, nbr, a[i], bf[i], b[i], c * c, e)
        du[0, i] = d0
        du[1, i] = d1
        if D > 2:
            du[2, i] = d2
        hit[i] = h
    return du, hit


def _grad(lat, p, radius, model, dim):
    """The pressure gradient as the engine scales it: d / n0 times gradient_row's sum."""
    pmin = _pmin_all(lat.X, p, lat.nbr, lat.off, radius)
    n0 = LatticeConstants.compute(radius, dim).n0
    return dim / n0 * _gradient_all(lat.X, p, pmin, lat.nbr, lat.off, radius, GRADIENT_MODELS[model].code).T


def _lap(lat, u, radius, model, dim, l0=1.0, bf=None):
    """The Laplacian as the engine scales it (``laplacian_coefficient``); ``bf`` the end of each
    row's fluid segment (default: every neighbour is fluid)."""
    c = LatticeConstants.compute(radius, dim)
    coef = laplacian_coefficient(LAPLACIAN_MODELS[model].code, c, dim, l0)  # the coefficient the solver uses
    a, b = lat.off[:-1], lat.off[1:]
    rows = np.arange(lat.n)
    U = np.ascontiguousarray(u.T)
    return coef * _laplacian_rows(lat.X, U, lat.nbr, a, b if bf is None else bf, b, rows, radius * l0,
                                  LAPLACIAN_MODELS[model].code).T


# -- tests ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("dim,radius", RADII)
def test_density_row_on_the_lattice(make_lattice, dim, radius):
    """Eq 5 at an interior lattice point is the lattice's n0 (rounding of ~50 terms); the count of
    too-close neighbours is 0 below l0 and the 2d nearest neighbours just above it."""
    lat = make_lattice(dim, int(np.ceil(radius)) + 1, radius)
    n, close = _density_all(lat.X, lat.nbr, lat.off, radius, 0.5)
    assert n[lat.c] == pytest.approx(LatticeConstants.compute(radius, dim).n0, rel=1e-14)
    assert close.max() == 0
    _, close = _density_all(lat.X, lat.nbr, lat.off, radius, 1.01)
    assert close[lat.c] == 2 * dim


@pytest.mark.parametrize("dim,radius", RADII)
@pytest.mark.parametrize("model", ["sum", "min"])
def test_gradient_exact_for_linear_field(make_lattice, dim, radius, model):
    lat = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius)
    a = np.array([3.0, -2.0, 0.5][:dim])
    p = 1000.0 + lat.x @ a  # positive everywhere, as pressures are
    g = _grad(lat, p, radius, model, dim)
    np.testing.assert_allclose(g[lat.c], a, atol=ROUNDING * 1000)


@pytest.mark.parametrize("dim,radius", RADII)
def test_cmps_gives_zero_for_linear_field_on_lattice(make_lattice, dim, radius):
    """Eq 13 subtracts the neighbour minima of both particles; on a lattice P_min_j - P_min_i
    equals P_j - P_i, so the pair factor is constant and the sum vanishes: CMPS is not consistent
    for a linear field (documented in docs/method.md); it only acts through particle disorder."""
    lat = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius)  # the neighbours' P_min: complete to 2 re
    a = np.array([3.0, -2.0, 0.5][:dim])
    p = 1000.0 + lat.x @ a
    g = _grad(lat, p, radius, "cmps", dim)
    np.testing.assert_allclose(g[lat.c], 0.0, atol=ROUNDING * 1000)
    assert np.abs(_grad(lat, p, radius, "sum", dim)[lat.c] - a).max() < ROUNDING * 1000  # sum is not zero


@pytest.mark.parametrize("model", ["sum", "cmps"])
def test_antisymmetric_models_conserve_momentum(make_lattice, model):
    """sum and cmps pair terms are antisymmetric: over a closed set of particles whose lists are
    all mutual, the pressure forces add up to zero (to rounding), even on a disordered cloud."""
    lat = make_lattice(2, 5, 3.5, jitter=0.2)
    p = np.random.default_rng(1).uniform(0, 5000, lat.n)
    g = _grad(lat, p, 3.5, model, 2)
    assert np.abs(g.sum(axis=0)).max() < 1e-9 * np.abs(g).max() * lat.n


def test_min_model_is_not_antisymmetric(make_lattice):
    # the test above can fail: the min model does not conserve momentum on a random field
    lat = make_lattice(2, 5, 3.5, jitter=0.2)
    p = np.random.default_rng(1).uniform(0, 5000, lat.n)
    g = _grad(lat, p, 3.5, "min", 2)
    assert np.abs(g.sum(axis=0)).max() > 1e-3 * np.abs(g).max()


@pytest.mark.parametrize("dim,radius", RADII)
@pytest.mark.parametrize("model", list(LAPLACIAN_MODELS))
@pytest.mark.parametrize("l0", [1.0, 0.012])
def test_laplacian_exact_for_quadratic_field(make_lattice, dim, radius, model, l0):
    """Exact at any spacing, with the coefficient the solver computes: a first version scaled the
    higher-order model's coefficient by 1/l0^2 twice (its weight re / r^3 already carries it), so
    at l0 = 0.012 m its viscosity was 6944 times too large; on the unit lattice that cannot show."""
    lat = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius, l0=l0)
    x = lat.x
    # u_k = sum_l A_kl x_l^2 + x_0 x_1 + linear: Laplacian 2 sum_l A_kl
    rng = np.random.default_rng(0)
    A = rng.uniform(-1, 1, (dim, dim))
    u = (x**2) @ A.T + (x[:, 0] * x[:, 1])[:, None] + x @ rng.uniform(-1, 1, (dim, dim))
    lap = _lap(lat, u, radius, model, dim, l0)
    np.testing.assert_allclose(lap[lat.c], 2 * A.sum(axis=1), atol=ROUNDING * 100)


@pytest.mark.parametrize("dim,radius", [(2, 3.5), (3, 2.1)])
@pytest.mark.parametrize("model", list(LAPLACIAN_MODELS))
def test_laplacian_wall_segment_has_zero_velocity(make_lattice, dim, radius, model):
    """The wall segment of a row (``nbr[b_fluid:b]``) counts with zero velocity: a quadratic field
    that vanishes on the planes x_0 = -1 and x_0 = -2, u_k = c_k (x_0 + 1)(x_0 + 2) (Laplacian
    2 c_k), with the particles of those planes listed as walls (zero velocity) and the others as
    fluid, gives the exact Laplacian at the centre; leaving the walls out does not."""
    lat = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius)
    x = lat.x
    c = np.array([1.5, -0.7, 0.4][:dim])
    u = ((x[:, 0] + 1) * (x[:, 0] + 2))[:, None] * c[None, :]
    wall = np.isin(np.round(x[:, 0]), [-1.0, -2.0])
    u[wall] = 0.0  # exactly the field's value there; walls have zero velocity
    # rows: fluid neighbours first, then wall neighbours (the engine's segments)
    rows = [np.r_[s[~wall[s]], s[wall[s]]].astype(np.int32) for s in lat.lists]
    nbr = np.concatenate(rows).astype(np.int32)
    b = np.cumsum([len(r) for r in rows])
    a = b - np.array([len(r) for r in rows])
    bf = a + np.array([np.count_nonzero(~wall[s]) for s in lat.lists])
    assert bf[lat.c] < b[lat.c]  # the centre has wall neighbours
    cst = LatticeConstants.compute(radius, dim)
    coef = laplacian_coefficient(LAPLACIAN_MODELS[model].code, cst, dim, 1.0)
    U = np.ascontiguousarray(u.T)
    ctr = np.array([lat.c])
    lap = coef * _laplacian_rows(lat.X, U, nbr, a, bf, b, ctr, radius, LAPLACIAN_MODELS[model].code)[:, 0]
    np.testing.assert_allclose(lap, 2 * c, atol=ROUNDING * 100)
    no_walls = coef * _laplacian_rows(lat.X, U, nbr, a, bf, bf, ctr, radius, LAPLACIAN_MODELS[model].code)[:, 0]
    assert np.abs(no_walls - 2 * c).max() > 0.1


def test_report_higher_order_coefficient_is_off_on_the_lattice():
    """The report's eq 17 coefficient (5 - d) re / n0 overestimates the Laplacian of |x|^2 on the
    2D lattice at re = 3.5 l0 by 79 %; emps normalises by the lattice sum instead. The lattice sums
    are recounted here by brute force."""
    k = np.arange(-4, 5)
    pts = np.stack(np.meshgrid(k, k), axis=-1).reshape(-1, 2)
    r = np.sqrt((pts**2).sum(axis=1))
    r = r[(r > 0) & (r < 3.5)]
    n0, inv_r_sum = (3.5 / r - 1).sum(), (3.5 / r).sum()
    c = LatticeConstants.compute(3.5, 2)
    assert (c.n0, c.inv_r_sum) == pytest.approx((n0, inv_r_sum), rel=1e-14)
    ratio = (5 - 2) / n0 * inv_r_sum / (2 * 2)
    assert ratio == pytest.approx(1.7928, abs=1e-4)


@pytest.mark.parametrize("dim,radius", RADII)
def test_pressure_smoothing_keeps_hydrostatic_field_and_damps_a_spike(make_lattice, dim, radius):
    """``smoothed_pressure`` carries each neighbour's pressure to x_i with rho g . (x_j - x_i), so a
    hydrostatic field P = rho |g| (h - y) is a fixed point at every particle, edge ones included
    (each term of the average equals P_i). A spike delta on one particle keeps (1 - alpha) delta
    there and gives each neighbour j the share alpha delta w_jc / sum_k w_jk (w floored at 0.5 l0).
    Rounding only."""
    lat = make_lattice(dim, 4, radius)
    x = lat.x
    rho, alpha, floor = 1000.0, 0.5, 0.5
    g = np.zeros(3)
    g[dim - 1] = -9.81
    p0 = rho * 9.81 * (10.0 - x[:, -1])

    def smooth(p):
        return _smooth_all(lat.X, p, lat.nbr, lat.off, radius, rho, g[0], g[1], g[2], floor, alpha)

    np.testing.assert_allclose(smooth(p0.copy()), p0, rtol=ROUNDING, atol=0)

    delta = 5000.0
    p = p0.copy()
    p[lat.c] += delta
    p = smooth(p)
    assert p[lat.c] - p0[lat.c] == pytest.approx((1 - alpha) * delta, rel=ROUNDING)
    for j in lat.lists[lat.c]:
        nj = lat.lists[j]
        w = radius / np.maximum(np.linalg.norm(x[nj] - x[j], axis=1), floor) - 1
        share = alpha * delta * w[list(nj).index(lat.c)] / w.sum()
        assert p[j] - p0[j] == pytest.approx(share, rel=1e-9)


@pytest.mark.parametrize("dim,radius", [(2, 3.5), (3, 2.1)])
def test_wall_pressure_is_the_carried_hydrostatic_pressure(make_lattice, dim, radius):
    """``carried_average`` (a wall particle's pressure) over fluid neighbours of a hydrostatic
    field P = rho |g| (h - y) gives rho |g| (h - y_wall) exactly at every wall point with fluid in
    reach (each carried term equals it; rounding only), 0 where that is negative (clipped), and 0
    with no fluid in reach."""
    lat = make_lattice(dim, 4, radius)
    x = lat.x
    up = x[:, -1]
    wall = up <= -3.0  # the two bottom layers
    rho = 1000.0
    g = np.zeros(3)
    g[dim - 1] = -9.81
    fluid_lists = [s[~wall[s]] for s in lat.lists]
    rows = np.nonzero(wall)[0]
    for h, far in ((10.0, False), (-3.5, False), (10.0, True)):
        p = np.where(wall, 0.0, rho * 9.81 * (h - up))
        lists = [np.zeros(0, np.int32) if far else s for s in fluid_lists]
        nbr = np.concatenate(lists).astype(np.int32)
        off = np.r_[0, np.cumsum([len(s) for s in lists])]
        got = _carried_rows(lat.X, p, nbr, off, rows, radius, rho, g[0], g[1], g[2], 0.5)
        want = 0.0 if far else np.maximum(rho * 9.81 * (h - up[rows]), 0.0)
        np.testing.assert_allclose(got, want, rtol=ROUNDING, atol=ROUNDING * rho * 9.81 * 10)
        if not far and h > 0:
            assert got.min() > 0


@pytest.mark.parametrize("dim", [2, 3])
def test_collision_row_exchanges_the_normal_velocity(dim):
    """``collision_row``: an approaching pair of fluid particles closer than the collision distance
    gets its normal relative velocity reversed and scaled by e, tangential velocities and the
    momentum unchanged (equal masses, Jacobi: each computes its change from the velocities before);
    against a fixed particle (the segment after b_fluid, zero velocity) the normal velocity is
    reversed and scaled by e; a separating pair or one farther than the distance is left alone.
    Rounding only (a handful of terms of size 1)."""
    rng = np.random.default_rng(dim)
    e, c = 0.2, 0.5
    for _ in range(20):
        n = rng.normal(size=dim)
        n /= np.linalg.norm(n)
        xi = rng.uniform(-1, 1, dim)
        x = np.stack([xi, xi + 0.3 * n])  # 0.3 < c
        u = rng.normal(size=(2, dim))
        vn = (u[0] - u[1]) @ n  # > 0: approaching
        X, U = np.ascontiguousarray(x.T), np.ascontiguousarray(u.T)
        nbr = np.array([1, 0], np.int32)
        a, b = np.array([0, 1]), np.array([1, 2])
        du, hit = _collision_all(X, U, nbr, a, b, b, c, e)  # both fluid
        un = u + du.T
        assert hit.tolist() == [vn > 0, vn > 0]
        if vn > 0:
            np.testing.assert_allclose((un[0] - un[1]) @ n, -e * vn, atol=1e-14)
        else:
            np.testing.assert_array_equal(du, 0.0)
        np.testing.assert_allclose(un.sum(axis=0), u.sum(axis=0), atol=1e-14)
        t = (un - u) - ((un - u) @ n)[:, None] * n[None, :]
        np.testing.assert_allclose(t, 0.0, atol=1e-14)
        # particle 1 as a fixed particle of zero velocity (the segment after b_fluid)
        U[:, 1] = 0.0
        du, hit = _collision_all(X, U, nbr, a, a, b, c, e)
        v0 = u[0] @ n
        assert hit[0] == (v0 > 0)
        if v0 > 0:
            assert (u[0] + du[:, 0]) @ n == pytest.approx(-e * v0, abs=1e-14)
        # beyond the collision distance: nothing
        du, hit = _collision_all(X, U, nbr, a, b, b, 0.29, e)
        assert not hit.any() and not du.any()


@pytest.mark.parametrize("dim,radius", RADII)
@pytest.mark.parametrize("model", list(GRADIENT_MODELS))
def test_every_gradient_model_gives_zero_for_a_uniform_pressure(make_lattice, dim, radius, model):
    """Every entry of the gradient registry: a uniform pressure exerts no force at an interior
    lattice point (the lattice is symmetric; min and cmps subtract P_min = P). Rounding of ~100
    terms of 1e5 Pa."""
    lat = make_lattice(dim, 2 * int(np.ceil(radius)) + 1, radius)
    p = np.full(lat.n, 1.0e5)
    g = _grad(lat, p, radius, model, dim)
    np.testing.assert_allclose(g[lat.c], 0.0, atol=ROUNDING * 1e5)
