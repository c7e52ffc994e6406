"""Pressure models: values, clipping, free surface, and C1 continuity of eq 18 at n0."""

import numpy as np
import pytest

from emps.physics.pressure import PRESSURE_MODELS, make_pressure_model

N0, RHO, C = 25.892, 1000.0, 20.0


def model(name, **kw):
    return make_pressure_model(PRESSURE_MODELS[name].Config(**kw), N0, RHO, C)


def test_linear_equation_of_state():
    m = model("linear")
    n = np.array([1.0, 1.01, 1.1]) * N0
    np.testing.assert_allclose(m.evaluate(n), RHO * C**2 * (n / N0 - 1), rtol=1e-14, atol=1e-9)
    assert m.evaluate(np.array([0.98 * N0]))[0] == 0.0  # negative clipped / free surface


@pytest.mark.parametrize("name", list(PRESSURE_MODELS))
def test_free_surface_particles_have_zero_pressure(name):
    m = model(name, surface_threshold=0.97)
    assert m.evaluate(np.array([0.5, 0.9, 0.969]) * N0).tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("name", list(PRESSURE_MODELS))
def test_never_negative_and_monotone(name):
    m = model(name)
    n = np.linspace(0, 1.5, 3001) * N0
    p = m.evaluate(n)
    assert (p >= 0).all()
    assert (np.diff(p) >= -1e-9).all()


@pytest.mark.parametrize("delta,p0,f", [(0.25, None, 0.99), (0.1, 2000.0, 0.9), (0.4, 500.0, 0.95), (0.3, None, 0.97)])
def test_hyperbolic_is_c1_at_n0(delta, p0, f):
    m = model("hyperbolic", delta=delta, reference_pressure=p0, zero_pressure_ratio=f, surface_threshold=0.5)
    h = 1e-6 * N0
    lo, mid, hi = m.evaluate(np.array([N0 - h, N0, N0 + h]))
    assert mid == pytest.approx(m.p0, rel=1e-12)
    # continuous: both sides approach P0 linearly in h (no jump)
    assert abs(lo - mid) <= 1.001 * m.slope_at_n0 * h and abs(hi - mid) <= 1.001 * m.slope_at_n0 * h
    slope_lo, slope_hi = (mid - lo) / h, (hi - mid) / h
    # one-sided differences differ from the slope by O(h P''), relative 1e-5 at this h
    assert slope_lo == pytest.approx(m.slope_at_n0, rel=1e-4)
    assert slope_hi == pytest.approx(m.slope_at_n0, rel=1e-4)


def test_hyperbolic_zero_at_n_fs_and_eq18_values():
    m = model("hyperbolic", delta=0.25, reference_pressure=1000.0, zero_pressure_ratio=0.9, surface_threshold=0.5)
    d, p0, nfs, ninf = 0.25, 1000.0, 0.9 * N0, 1.25 * N0
    a = p0 / ((1 - nfs / ninf) * (1 + d) / d - 1)
    n1, n2 = 0.95 * N0, 1.02 * N0
    expected = [0.0, a * ((ninf - nfs) / (ninf - n1) - 1),
                a * N0 * (ninf - nfs) / (ninf - N0) ** 2 * (n2 / N0 - 1) + p0]
    np.testing.assert_allclose(m.evaluate(np.array([nfs, n1, n2])), expected, rtol=1e-12, atol=1e-9)


def test_default_reference_pressure_matches_sound_speed():
    m = model("hyperbolic", delta=0.25)
    assert m.bulk_modulus == pytest.approx(RHO * C**2, rel=1e-12)


@pytest.mark.parametrize("name", list(PRESSURE_MODELS))
def test_params_is_the_named_tuple_the_compiled_law_reads(name):
    """``params()`` is a ``PressureParams`` named tuple whose fields are the model's own
    constants (rho c^2 or A, n0, beta n0, n_fs, n_inf), and the compiled ``pressure_of`` with it
    gives ``evaluate``'s values (both the same code: equal bit for bit)."""
    from emps.physics.pressure import PressureParams, pressure_of

    m = model(name, surface_threshold=0.97)
    prm = m.params()
    assert isinstance(prm, PressureParams)
    assert prm.pressure_n0 == N0 and prm.pressure_n_surface == pytest.approx(0.97 * N0, rel=1e-15)
    if name == "linear":
        assert (prm.pressure_scale, prm.pressure_n_fs, prm.pressure_n_inf) == (RHO * C**2, 0.0, 0.0)
    else:
        assert (prm.pressure_scale, prm.pressure_n_fs, prm.pressure_n_inf) == (m.a, m.n_fs, m.n_inf)
    n = np.linspace(0.9, 1.2, 31) * N0
    assert [pressure_of(v, m.code, prm) for v in n] == m.evaluate(n).tolist()
    assert m.evaluate(np.array([1.1 * N0]))[0] > 0
