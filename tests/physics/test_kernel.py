"""n0 and lambda0 from lattice sums (eq 5, 9) against independently known values."""

import numpy as np
import pytest

from emps.physics.kernel import (
    LatticeConstants,
    in_support,
    initial_number_density,
    laplacian_lambda,
    weight,
    weight_np,
)

# Values quoted in the issue (computed from the lattice definition, 5 significant digits).
KNOWN = [(3.5, 2, 25.892, 3.0337), (2.1, 2, 6.5397, None), (2.1, 3, 14.419, None)]


@pytest.mark.parametrize("radius,dim,n0,lam", KNOWN)
def test_lattice_constants_match_known_values(radius, dim, n0, lam):
    c = LatticeConstants.compute(radius, dim)
    assert c.n0 == pytest.approx(n0, abs=6e-4)  # quoted to 5 significant digits
    if lam is not None:
        assert c.lambda0 == pytest.approx(lam, abs=6e-5)


def test_n0_by_hand_2d_re21():
    # re = 2.1 l0 in 2D: 4 neighbours at 1, 4 at sqrt 2, 4 at 2 (2.1 < sqrt 5)
    expected = 4 * (2.1 - 1) + 4 * (2.1 / np.sqrt(2) - 1) + 4 * (2.1 / 2 - 1)
    assert initial_number_density(2.1, 2) == pytest.approx(expected, rel=1e-14)


def test_lambda_scales_with_l0_squared():
    expected = LatticeConstants.compute(3.5, 2).lambda0 * 0.012**2
    assert laplacian_lambda(3.5, 2, 0.012) == pytest.approx(expected, rel=1e-14)


def test_weight_function_is_the_formula_and_in_support_masks_it():
    """Eq 4: ``weight`` is the formula re/r - 1 alone, given 1/r (compiled and NumPy alike); the
    support 0 < r < re is ``in_support`` on squared distances, which callers use to mask it: beyond
    re the formula is negative, and at r = 0 infinite, and neither may reach a sum."""
    r = np.array([0.5, 1.0, 2.0, 3.5, 4.0])
    np.testing.assert_allclose([weight(1.0 / v, 3.5) for v in r], 3.5 / r - 1, rtol=1e-15)
    np.testing.assert_allclose(weight_np(1.0 / r, 3.5), 3.5 / r - 1, rtol=1e-15)
    assert weight(1.0 / 4.0, 3.5) == pytest.approx(-0.125, rel=1e-15)  # unmasked: the caller's job
    assert [bool(in_support(v * v, 3.5**2)) for v in (0.0, 0.5, 3.4999, 3.5, 4.0)] == [False, True, True, False, False]
    masked = [weight(1.0 / v, 3.5) if in_support(v * v, 3.5**2) else 0.0 for v in (1.0, 3.5, 4.0)]
    assert masked == [pytest.approx(2.5), 0.0, 0.0]


def test_lattice_sums_use_only_the_support():
    """n0 counts the lattice points with 0 < r < re only (the origin and the points at or beyond re
    left out): recounted by hand for re = 2.1 l0 in 3D (6 at 1, 12 at sqrt 2, 8 at sqrt 3, 6 at 2)."""
    expected = 6 * (2.1 - 1) + 12 * (2.1 / np.sqrt(2) - 1) + 8 * (2.1 / np.sqrt(3) - 1) + 6 * (2.1 / 2 - 1)
    assert initial_number_density(2.1, 3) == pytest.approx(expected, rel=1e-14)
