"""n0 and lambda0 from lattice sums (eq 5, 9) against independently known values."""

import numpy as np
import pytest

from emps.physics.kernel import LatticeConstants, initial_number_density, laplacian_lambda, weight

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
    assert laplacian_lambda(3.5, 2, 0.012) == pytest.approx(LatticeConstants.compute(3.5, 2).lambda0 * 0.012**2, rel=1e-14)


def test_weight_function():
    assert weight(1.0, 3.5) == pytest.approx(2.5)
    assert weight(3.5, 3.5) == 0.0
    assert weight(4.0, 3.5) == 0.0
    assert weight(0.0, 3.5) == 0.0  # a particle never weighs itself
