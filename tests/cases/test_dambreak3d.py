"""The ``dambreak3d`` case (SPHERIC Test 2) as set up, and its validator fed with the experiment."""

import numpy as np
import pytest

import emps
from emps.particles import FLUID, WALL
from emps.validation import VALIDATORS
from emps.validation.rundata import RunData
from emps.validation.spheric2 import LEVELS, PRESSURES, experiment


def test_case_geometry_probes_and_particles():
    case = emps.load_case("dambreak3d")
    assert case.case.dim == 3 and case.time.end == 6.0
    assert [p.name for p in case.probes] == list(PRESSURES) + list(LEVELS)
    pts = {p.name: p.point for p in case.probes}
    box = case.geometry.obstacles[0]
    assert (box.min, box.max) == ([0.66, 0.30, 0.0], [0.82, 0.70, 0.16])
    for k in (1, 2, 3, 4):  # on the face towards the water, just outside it
        assert pts[f"P{k}"][0] > box.max[0] and pts[f"P{k}"][0] - box.max[0] < 0.01
    for k in (5, 6, 7, 8):  # on the top
        assert box.min[0] < pts[f"P{k}"][0] < box.max[0] and 0 <= pts[f"P{k}"][2] - box.max[2] < 0.01
    # the file's 'H1' column is the gauge at x = 1.488 m, its 'H3' the one at 0.496 m (data header)
    assert pts["H1"] == [1.488, 0.5] and pts["H3"] == [0.496, 0.5]
    sim = emps.Simulation(case)
    p = sim.particles
    xf = p.x[p.kind == FLUID]
    xw = p.x[p.kind == WALL]
    # the column as re-meshed at l0 = 0.04 m: x = 2.00..3.20 (the tank is 80 cells), 1.0 wide, 14 layers
    assert p.n_fluid == 30 * 25 * 14
    assert np.allclose(xf.min(axis=0), [2.02, 0.02, 0.02]) and np.allclose(xf.max(axis=0), [3.18, 0.98, 0.54])
    in_box = np.all((xw > [0.66, 0.30, 0.0]) & (xw < [0.82, 0.70, 0.16]), axis=1)
    assert in_box.sum() == 4 * 10 * 4  # two layers from every exposed face fill a 4-cell-thick box


def test_validator_against_the_experiment_itself():
    """The experiment's series given back as a run: zero errors, bounds passed."""
    ex = experiment()
    sel = ex["t"] <= 6.2
    t = ex["t"][sel]
    probes = {"t": t}
    for name in PRESSURES + LEVELS:
        probes[name] = ex[name][sel]
    rd = RunData(run_dir=None, case=emps.load_case("dambreak3d"), summary={"status": "completed"}, probes=probes)
    m = VALIDATORS["dambreak3d"].metrics(rd)
    assert m["P1_impact_time"]["reference"] == pytest.approx(0.393, abs=0.001)  # the data header's figure
    assert m["P1_peak"]["reference"] == pytest.approx(11239.4)
    for name in PRESSURES:
        assert m[f"{name}_impact_time"]["error"] == 0.0 and m[f"{name}_peak"]["error"] == 0.0
    for name in LEVELS:
        assert m[f"{name}_rms"]["value"] == 0.0
    assert all(m[k]["pass"] for k in ("P1_impact_time", "P1_peak", "H2_rms", "H4_rms"))
    # and a late, doubled impact fails both P1 bounds
    probes["P1"] = 2.0 * np.interp(t - 0.06, ex["t"], ex["P1"])
    m = VALIDATORS["dambreak3d"].metrics(rd)
    assert m["P1_impact_time"]["pass"] is False and m["P1_peak"]["pass"] is False
