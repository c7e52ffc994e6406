"""Physics checks on short runs: mass conservation, hydrostatic pressure, the API."""

import numpy as np
import pytest

import emps
from emps.particles import FLUID
from emps.validation.reference import hydrostatic_error


@pytest.mark.parametrize("model", ["linear", "hyperbolic"])
def test_hydrostatic_pressure_coarse(model, tmp_path):
    """Still water at l0 = 0.024 m (20 x 18 particles): p_A averaged over 0.8-1.5 s within 7 % of
    rho g h. The report's resolution meets 5 % (slow test and docs); half the resolution adds about
    one l0 of free-surface deficit (rho g l0 / (rho g h) = 5.6 %) at worst, hence 7 %."""
    res = emps.run("hydrostatic", out=tmp_path, overrides={
        "time.end": 1.5, "resolution.l0": 0.024, "pressure.model": model,
        "output.vtu": False, "output.snapshots": False})
    assert res.status == "completed" and res.summary["n_out"] == 0
    e = hydrostatic_error(res.probes["t"], res.probes["p_A"], 1000.0, 9.8, 0.432, 0.8, 1.5)
    assert abs(e["relative_error"]) < 0.07, e


def test_mass_is_conserved_and_fluid_stays_in_tank(tmp_path):
    sim = emps.Simulation(emps.load_case("dambreak", {"resolution.l0": 0.024, "time.end": 0.4,
                                                      "output.vtu": False, "output.snapshots": False}))
    res = sim.run(tmp_path, progress=False)
    p = sim.particles
    assert res.summary["n_fluid"] == np.count_nonzero(p.kind[: p.n_fluid] == FLUID) + res.summary["n_out"]
    assert res.summary["n_out"] == 0
    xf = p.x[: p.n_fluid]
    assert xf[:, 0].min() > 0 and xf[:, 0].max() < 0.864 and xf[:, 1].min() > 0
    assert res.probes["front"][-1] > 0.6  # the surge has travelled


def test_python_api_reads_probes_back(tmp_path):
    res = emps.run("dambreak", out=tmp_path,
                   overrides={"time.end": 0.02, "output.vtu": False, "output.snapshots": False})
    back = emps.read_probes(tmp_path)
    np.testing.assert_allclose(back["t"], res.probes["t"], rtol=1e-9)
    np.testing.assert_allclose(back["front"], res.probes["front"], rtol=1e-9)
