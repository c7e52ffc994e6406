"""The density and free-surface models (``emps.physics.density``, ``emps.physics.surface``) and the
dynamic collision (``emps.physics.collision.dynamic_collision_row``) against exact answers: lattice sums, linear and
quadratic fields, a hydrostatic field, two-particle collisions. The sums run through the production
row functions (compiled wrappers, the conftest lattice's brute-force lists). Tolerances: rounding
of ~50-120 pair terms of the field's magnitude, a few hundred ulps."""

import math

import numpy as np
import pytest
from numba import njit

from emps.physics.collision import dynamic_collision_row
from emps.physics.density import density_terms_row
from emps.physics.hydrostatic import hydrostatic_pressure
from emps.physics.kernel import LatticeConstants
from emps.physics.surface import flat_surface_asymmetry

RADII = [(2, 3.5), (2, 2.1), (3, 2.1), (3, 3.5)]
ROUNDING = 1e-11


@njit(cache=True)
def _terms(X, U, N, nbr, off, nfluid_end, re, h0, h1, h2):
    """density_terms_row of every particle: [n, 5] (n*, close, |F|^2, div sum, diffusion sum); the
    fluid segment of row i ends at ``nfluid_end[i]``."""
    n = X.shape[1]
    out = np.zeros((n, 5))
    for i in range(n):
        if X.shape[0] == 2:
            s, c, f2, dv, df = density_terms_row(2, i, X, U, N, nbr, off[i], nfluid_end[i], off[i + 1], re, re * re,
                                                 0.25, h0, h1, h2)
        else:
            s, c, f2, dv, df = density_terms_row(3, i, X, U, N, nbr, off[i], nfluid_end[i], off[i + 1], re, re * re,
                                                 0.25, h0, h1, h2)
        out[i, 0] = s
        out[i, 1] = c
        out[i, 2] = f2
        out[i, 3] = dv
        out[i, 4] = df
    return out


def _run_terms(lat, u, n, radius, h=(0.0, 0.0, 0.0)):
    U = np.ascontiguousarray(u.T)
    return _terms(lat.X, U, n, lat.nbr, lat.off, lat.off[1:].copy(), radius, *h)


@pytest.mark.parametrize("dim,radius", RADII)
def test_divergence_of_a_linear_velocity_field_is_its_trace(make_lattice, dim, radius):
    """u = A x: sum (u_j - u_i).(x_j - x_i)/r^2 w = sum (r^T A r)/r^2 w = tr(A)/d n0 on the lattice
    (its symmetry), so d/n0 times the sum is tr(A) exactly, with or without a rotation part."""
    lat = make_lattice(dim, int(np.ceil(radius)) + 1, radius)
    A = np.array([[0.3, -1.2, 0.4], [0.7, -0.5, 0.1], [0.2, 0.9, 0.8]])[:dim, :dim]
    t = _run_terms(lat, lat.x @ A.T, np.zeros(lat.n), radius)
    n0 = LatticeConstants.compute(radius, dim).n0
    assert dim / n0 * t[lat.c, 3] == pytest.approx(np.trace(A), abs=ROUNDING * 10)
    assert t[lat.c, 0] == pytest.approx(n0, rel=1e-14)


@pytest.mark.parametrize("dim,radius", RADII)
def test_diffusion_leaves_a_hydrostatic_field_and_is_the_laplacian_of_a_quadratic(make_lattice, dim, radius):
    """The hydrostatic correction: n = n0 + h.x gives a zero diffusion sum exactly (each pair term
    is zero), whatever h; without it the same field would diffuse on a truncated neighbourhood
    (checked at a corner row). A quadratic n = |x|^2 gives 2d/(n0 lambda0) sum = lap n = 2d exactly
    (the standard Laplacian's lattice normalisation)."""
    lat = make_lattice(dim, int(np.ceil(radius)) + 1, radius)
    h = np.array([0.02, -0.37, 0.11])
    n = 25.0 + lat.x @ h[:dim]
    t = _run_terms(lat, np.zeros_like(lat.x), n, radius, tuple(h))
    assert np.abs(t[:, 4]).max() < ROUNDING * 100  # every row, the truncated ones at the edges too
    corner = int(np.argmax(lat.x.sum(axis=1)))
    assert abs(_run_terms(lat, np.zeros_like(lat.x), n, radius)[corner, 4]) > 0.1  # uncorrected: not zero
    c = LatticeConstants.compute(radius, dim)
    t = _run_terms(lat, np.zeros_like(lat.x), (lat.x**2).sum(axis=1), radius)
    assert 2 * dim / (c.n0 * c.lambda0) * t[lat.c, 4] == pytest.approx(2 * dim, rel=1e-12)


@pytest.mark.parametrize("dim,radius", RADII)
def test_the_asymmetry_vector_is_zero_inside_and_the_flat_value_on_a_flat_surface(make_lattice, dim, radius):
    """Inside a full neighbourhood F = 0 (symmetry); a particle in the top row of a flat block has
    |F| = F_flat n0 (the lattice sum ``flat_surface_asymmetry``, unscaled here), and one row
    lower less."""
    lat = make_lattice(dim, int(np.ceil(radius)) + 1, radius)
    t = _run_terms(lat, np.zeros_like(lat.x), np.zeros(lat.n), radius)
    assert t[lat.c, 2] < ROUNDING
    keep = lat.x[:, -1] <= 0  # the half-lattice below the centre's row
    from conftest import Lattice
    half = Lattice(np.ascontiguousarray(lat.x[keep]), int(np.nonzero(np.flatnonzero(keep) == lat.c)[0][0]), radius)
    t = _run_terms(half, np.zeros_like(half.x), np.zeros(half.n), radius)
    n0 = LatticeConstants.compute(radius, dim).n0
    flat = flat_surface_asymmetry(radius, dim) * n0
    assert math.sqrt(t[half.c, 2]) == pytest.approx(flat, rel=1e-12)
    below = int(np.argmin(((half.x - half.x[half.c] + np.eye(dim)[-1]) ** 2).sum(axis=1)))
    assert math.sqrt(t[below, 2]) < flat
    assert 0.1 < flat_surface_asymmetry(radius, dim) < 1.0


def test_hydrostatic_pressure_of_a_block():
    """rho |g| (top + l0/2 - y) per lattice column, with the vertical taken from gravity (here the
    second axis in 2D, the third in 3D)."""
    l0 = 0.1
    xs, ys = np.meshgrid((np.arange(4) + 0.5) * l0, (np.arange(3) + 0.5) * l0, indexing="ij")
    x = np.c_[xs.ravel(), ys.ravel()]
    x = x[~((x[:, 0] > 0.3) & (x[:, 1] > 0.2))]  # the last column one row lower
    p = hydrostatic_pressure(x, np.array([0.0, -10.0]), 1000.0, l0)
    top = np.where(x[:, 0] > 0.3, 0.2, 0.3)
    np.testing.assert_allclose(p, 1000.0 * 10.0 * (top - x[:, 1]), rtol=1e-12)
    x3 = np.c_[x[:, 0], np.zeros(len(x)), x[:, 1]]
    np.testing.assert_allclose(hydrostatic_pressure(x3, np.array([0.0, 0.0, -10.0]), 1000.0, l0), p, rtol=1e-12)
    assert not hydrostatic_pressure(x, np.zeros(2), 1000.0, l0).any()


@njit(cache=True)
def _dpc(X, U, P, nbr, a, bf, b, dc, eta2, scale, lam, lo, hi):
    n = X.shape[1]
    out = np.zeros((X.shape[0], n))
    hit = np.zeros(n, np.bool_)
    for i in range(n):
        if X.shape[0] == 2:
            d0, d1, d2, h = dynamic_collision_row(2, i, X, U, P, nbr, a[i], bf[i], b[i], dc, eta2, scale, lam, lo, hi)
        else:
            d0, d1, d2, h = dynamic_collision_row(3, i, X, U, P, nbr, a[i], bf[i], b[i], dc, eta2, scale, lam, lo, hi)
        out[0, i] = d0
        out[1, i] = d1
        if X.shape[0] > 2:
            out[2, i] = d2
        hit[i] = h
    return out, hit


def _pair(r, u1, p=(0.0, 0.0), fixed=False, dc=1.0):
    """Two particles on the x axis at distance r; particle 0 moves at u1 (m/s, along +x towards 1);
    particle 1 is fluid (segment ends after it) or a fixed wall particle."""
    X = np.array([[0.0, r], [0.0, 0.0]])
    U = np.array([[u1, 0.0], [0.0, 0.0]])
    nbr = np.array([1, 0], np.int32)
    a = np.array([0, 1], np.int64)
    b = np.array([1, 2], np.int64)
    bf = a if fixed else b  # fixed: the neighbour is not in the fluid segment
    return _dpc(X, U, np.array(p, dtype=np.float64), nbr, a, bf, b, dc, 0.0, 1e-3, 0.1, 0.0, 1e9)


def test_dynamic_collision_of_two_approaching_particles():
    """Closer than dc/2 (k = 1, eta = 0): the approaching normal velocity is shared, du_0 = -u/2
    against a fluid particle (momentum conserved: du_1 = +u/2) and -u against a fixed one; at
    0.8 dc the change is scaled by chi = sqrt(1/0.8 - 1) = 0.5. Beyond dc nothing happens."""
    du, hit = _pair(0.4, 2.0)
    assert du[0, 0] == pytest.approx(-1.0, rel=1e-14) and du[0, 1] == pytest.approx(1.0, rel=1e-14)
    assert abs(du[0].sum()) < 1e-14 and hit.all()
    du, _ = _pair(0.4, 2.0, fixed=True)
    assert du[0, 0] == pytest.approx(-2.0, rel=1e-14)
    du, _ = _pair(0.8, 2.0)
    assert du[0, 0] == pytest.approx(-0.5 * 1.0, rel=1e-14)
    du, hit = _pair(1.0, 2.0)
    assert not hit.any() and not du.any()


def test_dynamic_collision_repulsion_by_the_background_pressure():
    """A pair at rest at 0.8 dc with P = 1000 and 3000 Pa: each is pushed away from the other by
    dt/rho chi min(max(lambda |P_i + P_j|, lo), hi) x_ij / r^2 (here dt/rho = 1e-3, lambda = 0.1,
    chi = 0.5, |x_ij| = 0.8): 1e-3 * 0.5 * 400 / 0.8 m/s, equal and opposite; a pair at zero
    pressure feels nothing."""
    du, hit = _pair(0.8, 0.0, p=(1000.0, 3000.0))
    expect = 1e-3 * 0.5 * 400.0 / 0.8
    assert du[0, 0] == pytest.approx(-expect, rel=1e-13) and du[0, 1] == pytest.approx(expect, rel=1e-13)
    assert hit.all()
    du, hit = _pair(0.8, 0.0)
    assert not hit.any() and not du.any()


@pytest.mark.parametrize("model", ["linear", "hyperbolic"])
def test_number_density_at_inverts_the_equation_of_state(model):
    """``number_density_at`` is the inverse of the law on P > 0 (to the bisection's 2^-80) and
    gives the law's zero for P = 0 (n0 linear, n_fs hyperbolic)."""
    from emps.physics.pressure import PRESSURE_MODELS, make_pressure_model

    cfg = PRESSURE_MODELS[model].Config(**({"delta": 0.3} if model == "hyperbolic" else {}))
    m = make_pressure_model(cfg, 25.0, 1000.0, 20.0)
    p = np.array([1.0, 500.0, 4000.0, 20000.0])
    np.testing.assert_allclose(m.state(m.number_density_at(p)), p, rtol=1e-10)
    zero = m.number_density_at(np.zeros(1))[0]
    assert zero == pytest.approx(25.0 if model == "linear" else 0.99 * 25.0, rel=1e-12)


@pytest.mark.parametrize("setting,key,what", [
    ({"density.model": "continuity", "wall.model": "one-layer"}, "density.model", "needs wall.model = 'particles'"),
    ({"density.model": "integral"}, "density.model", "unknown density model"),
    ({"surface.model": "gradient"}, "surface.model", "unknown free-surface model"),
    ({"collision.model": "soft"}, "collision.model", "unknown collision model"),
    ({"density.model": "continuity", "density.diffusion": -0.1}, "density.diffusion", "greater than or equal to 0"),
    ({"collision.background": 2.0}, "collision.background", "less than or equal to 1"),
    # a key of another model of the family
    ({"density.diffusion": 0.5}, "density.diffusion", 'density.model = "summation" does not take diffusion'),
    ({"collision.model": "fixed", "collision.background": 0.1}, "collision.background",
     'collision.model = "fixed" does not take background'),
    ({"collision.distance": 0.8}, "collision.distance", "collision.model = \"dynamic\" does not take distance.*"
     "its range is key 'collision.range'"),
    ({"pressure.model": "linear", "pressure.delta": 0.3}, "pressure.delta",
     'pressure.model = "linear" does not take delta'),
    ({"surface.asymmetry": 0.3}, "surface.asymmetry", 'surface.model = "number-density" does not take'),
    ({"shifting.coefficient": 0.1}, "shifting.coefficient", 'shifting.model = "none" does not take coefficient'),
])
def test_bad_model_keys_name_the_key(setting, key, what):
    """Each bad model key is refused with a CaseError (exit 2 on the command line) naming it."""
    from emps import load_case
    from emps.case.schema import CaseError

    with pytest.raises(CaseError, match=rf"key '{key}'.*{what}"):
        load_case("dambreak", setting)
