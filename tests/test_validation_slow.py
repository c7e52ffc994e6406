"""Slow validation of the built-in cases at their shipped settings (python -m pytest -m slow).

Bounds are those of the solver-core issue: hydrostatic p_A over 1-3 s within 5 % of rho g h for
both pressure models; dam-break front within RMS 0.10 in Z of Martin & Moyce n^2 = 2 (Table 2) up
to Z = 3.8."""

import pytest

import emps
from emps.analysis import front_error, hydrostatic_error

pytestmark = pytest.mark.slow
QUIET = {"output.vtu": False, "output.snapshots": False}


@pytest.mark.parametrize("model", ["hyperbolic", "linear"])
def test_hydrostatic_full(model, tmp_path):
    res = emps.run("hydrostatic", out=tmp_path, overrides={**QUIET, "pressure.model": model})
    e = hydrostatic_error(res.probes["t"], res.probes["p_A"], 1000.0, 9.8, 0.432, 1.0, 3.0)
    assert abs(e["relative_error"]) < 0.05, e


def test_dambreak_front_martin_moyce(tmp_path):
    res = emps.run("dambreak", out=tmp_path, overrides=QUIET)
    e = front_error(res.probes["t"], res.probes["front"], 0.216, 9.8, z_max=3.8)
    assert e["n_points"] >= 12
    assert e["rms_Z"] < 0.10, e
