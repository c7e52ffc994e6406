"""Validation metrics on synthetic data with known answers, the water-level probe on exact
lattices, and the case validators fed with the experiments themselves."""

import math

import numpy as np
import pytest

import emps
from emps.outputs.probes import LevelProbe, water_level
from emps.particles import FLUID, WALL
from emps.validation import VALIDATORS
from emps.validation import metrics as M
from emps.validation.cases import LOB_LEVEL, LOB_PRESSURE
from emps.validation.reference import MM_FRONT_N2_2, load_reference
from emps.validation.rundata import RunData


# -- metrics ------------------------------------------------------------------------------------
def test_curve_error_linear_is_exact_and_range_is_respected():
    # a linear simulated curve is interpolated exactly: the difference is the offset everywhere
    xs = np.linspace(0.0, 2.0, 7)
    xr = np.array([-1.0, 0.1, 0.77, 1.5, 2.0, 3.0])  # -1 and 3 lie outside the run
    e = M.curve_error(xs, 2 * xs + 0.25, xr, 2 * xr)
    assert e["n_points"] == 4
    assert e["rms"] == pytest.approx(0.25, abs=1e-12)
    assert e["bias"] == pytest.approx(0.25, abs=1e-12)
    assert e["max_abs"] == pytest.approx(0.25, abs=1e-12)
    # errors of +a and -a: rms a, bias 0
    e = M.curve_error(xs, 0 * xs, np.array([0.5, 1.5]), np.array([0.3, -0.3]))
    assert e["rms"] == pytest.approx(0.3) and e["bias"] == pytest.approx(0.0, abs=1e-15)
    assert M.curve_error(xs, xs, np.array([5.0]), np.array([1.0]))["n_points"] == 0


def test_first_crossing_and_impact():
    t = np.linspace(0, 1, 11)
    assert M.first_crossing(t, 10 * t, 2.5) == pytest.approx(0.25, abs=1e-12)  # between samples, linear
    assert math.isnan(M.first_crossing(t, 0 * t, 0.1))
    assert M.first_crossing(t, 1 + t, 0.5) == 0.0
    # a triangular pulse (peak 3 at t = 1.2) and a larger, later one (5 at t = 4) outside the window
    t = np.linspace(0, 5, 501)
    p = np.maximum(0, 3 - 15 * np.abs(t - 1.2)) + np.maximum(0, 5 - 15 * np.abs(t - 4.0))
    r = M.impact(t, p, 0.3, 1.0)
    assert r["impact_time"] == pytest.approx(1.2 - 2.7 / 15, abs=1e-9)
    assert r["peak"] == pytest.approx(3.0) and r["peak_time"] == pytest.approx(1.2)
    assert M.impact(t, p, 0.3, 5.0)["peak"] == pytest.approx(5.0)


def test_window_stats_of_a_sine():
    # whole periods sampled evenly: mean exact, std A / sqrt(2), max - min = 2A (samples on the extremes)
    t = np.arange(0, 2.0, 0.01)
    v = 4233.6 + 50 * np.sin(2 * np.pi * 5 * t)
    w = M.window_stats(t, v, 0.0, 2.0)
    assert w["mean"] == pytest.approx(4233.6, rel=1e-12)
    assert w["std"] == pytest.approx(50 / math.sqrt(2), rel=1e-9)
    assert w["peak_to_peak"] == pytest.approx(100, rel=1e-9)
    assert w["n_samples"] == 200


def test_convergence_rate():
    h = np.array([0.012, 0.006, 0.003])
    r = M.convergence_rate(h, 3.0 * h**1.5)
    assert r["rate"] == pytest.approx(1.5, abs=1e-12)
    assert r["pairwise"] == pytest.approx([1.5, 1.5], abs=1e-12)
    assert M.convergence_rate(h, [0.2, 0.1, 0.05])["pairwise"] == pytest.approx([1.0, 1.0])


def test_self_convergence_recovers_the_order():
    x = np.linspace(0, 1, 50)
    h = [0.04, 0.02, 0.01, 0.005]
    exact = np.sin(3 * x)
    curves = [exact + 7.0 * hk**1.7 * np.cos(x) for hk in h]  # error C(x) h^1.7
    r = M.self_convergence(h, curves)
    assert r["order"] == pytest.approx([1.7, 1.7], abs=1e-9)
    assert len(r["differences"]) == 3


# -- water-level probe ----------------------------------------------------------------------------
class _Particles:
    def __init__(self, x):
        self.x = np.asarray(x, dtype=float)
        self.kind = np.full(len(self.x), FLUID, np.int8)
        self.n_fluid = len(self.x)


def _columns(heights, l0, x0=0.0, y0=0.0):
    """Lattice columns at x = x0 + (i + 1/2) l0, column i with heights[i] layers from y0 up."""
    pts = [(x0 + (i + 0.5) * l0, y0 + (k + 0.5) * l0) for i, n in enumerate(heights) for k in range(n)]
    return np.array(pts, dtype=float).reshape(-1, 2)


@pytest.mark.parametrize("point", [0.045, 0.05, 0.0525])  # on a column, between two, off-centre
def test_level_of_a_lattice_block_is_exact(point):
    l0 = 0.01
    pr = LevelProbe("h", [point], l0)
    assert pr.sample(_Particles(_columns([30] * 10, l0))) == pytest.approx(0.3, abs=1e-12)
    assert water_level(_columns([30] * 10, l0), np.array([point]), l0, 0.75 * l0) == pytest.approx(0.3, abs=1e-12)


def test_level_ignores_drops_reads_joined_jets_and_zero_when_dry():
    l0 = 0.01
    body = _columns([12] * 6, l0)
    drop = np.array([[0.025, 0.30], [0.025, 0.31]])  # a drop far above the body
    assert LevelProbe("h", [0.025], l0).sample(_Particles(np.vstack([body, drop]))) == pytest.approx(0.12)
    assert LevelProbe("h", [0.5], l0).sample(_Particles(np.vstack([body, drop]))) == 0.0  # dry floor
    # a plunging jet: a wall of water 20 layers high at columns 4-5, an arm at layer 19 reaching out
    # over columns 6-11, and 2 layers of water under it: an air pocket between. The gauge at column
    # 9 sees the arm's top, 20 l0 (the definition kept: outputs/probes.py says why)
    wall = _columns([20, 20], l0, x0=4 * l0)
    arm = _columns([1] * 6, l0, x0=6 * l0, y0=19 * l0)
    film = _columns([2] * 6, l0, x0=6 * l0)
    x = np.vstack([_columns([12] * 4, l0), wall, arm, film])
    assert LevelProbe("h", [9.5 * l0], l0).sample(_Particles(x)) == pytest.approx(20 * l0)
    # the arm broken off (shifted up by 3 l0): a drop, not counted; the film is read
    x2 = np.vstack([_columns([12] * 4, l0), wall, arm + [0, 3 * l0], film])
    assert LevelProbe("h", [9.5 * l0], l0).sample(_Particles(x2)) == pytest.approx(2 * l0)


def test_front_follows_a_detached_tip_on_the_floor_not_drops_in_the_air():
    from emps.outputs.probes import FrontProbe

    l0 = 0.01
    body = _columns([10] * 10, l0)  # rightmost particle at 9.5 l0
    tip = _columns([1] * 3, l0, x0=12 * l0)  # on the floor, its first centre 3 l0 ahead of the body's last
    far = _columns([1] * 2, l0, x0=30 * l0)  # a puddle 15 l0 further: not the front
    drop = np.array([[20.5 * l0, 5.5 * l0]])  # a drop in the air ahead
    pr = FrontProbe("front", l0)
    assert pr.sample(_Particles(body)) == pytest.approx(9.5 * l0)
    assert pr.sample(_Particles(np.vstack([body, tip, far, drop]))) == pytest.approx(14.5 * l0)
    assert pr.sample(_Particles(np.vstack([body, tip + [1.5 * l0, 0.0]]))) == pytest.approx(9.5 * l0)  # 4.5 l0 > 4 l0
    assert pr.sample(_Particles(np.vstack([body, tip + [0.0, 2.0 * l0]]))) == pytest.approx(9.5 * l0)  # off the floor


def test_level_probe_3d_and_skips_non_fluid():
    l0 = 0.02
    g = np.meshgrid(*[(np.arange(n) + 0.5) * l0 for n in (5, 5, 8)], indexing="ij")
    p = _Particles(np.stack([a.ravel() for a in g], axis=1))
    pr = LevelProbe("h", [0.05, 0.04], l0)
    assert pr.sample(p) == pytest.approx(8 * l0)
    p.kind[p.x[:, 2] > 5 * l0] = WALL  # not fluid: not counted
    assert pr.sample(p) == pytest.approx(5 * l0)


def test_level_probe_in_a_case_reads_the_initial_column(tmp_path):
    res = emps.run("lobovsky", out=tmp_path, overrides={"time.end": 0.001, "resolution.l0": 0.02,
                                                        "output.vtu": False, "output.snapshots": False})
    assert res.status == "completed"
    assert res.probes["H1"][0] == pytest.approx(0.3, abs=1e-12)  # inside the column: H
    assert res.probes["H2"][0] == 0.0 and res.probes["H4"][0] == 0.0  # dry floor downstream


def test_level_probe_point_schema():
    with pytest.raises(emps.CaseError, match="probes.5.point"):
        emps.load_case("lobovsky", ["probes.5.point=[0.3, 0.1]"])
    with pytest.raises(emps.CaseError, match="needs a point"):
        emps.load_case("dambreak", {"probes": [{"name": "h", "kind": "level"}]})


# -- validators fed with the reference data ------------------------------------------------------
def _fake_run(case_name, probes, overrides=None):
    case = emps.load_case(case_name, overrides)
    return RunData(run_dir=None, case=case, summary={"status": "completed"}, probes=probes)


@pytest.mark.parametrize("shift", [0.0, 0.1])
def test_dambreak_front_metric_against_martin_moyce_itself(shift):
    """The experiment's own points, turned into a run in metres and seconds with the case's a and g,
    give an RMS of exactly the shift: checks T = t sqrt(2g/a), Z = z/a and the Z <= 3.8 cut."""
    ref = load_reference(MM_FRONT_N2_2)
    T, Z = ref["T_n_t_sqrt_g_over_a"], ref["Z_z_over_a"]
    a, g = 0.216, 9.8
    rd = _fake_run("dambreak", {"t": T / math.sqrt(2 * g / a), "front": (Z + shift) * a})
    m = VALIDATORS["dambreak"].metrics(rd)
    assert m["front_rms_Z"]["value"] == pytest.approx(shift, abs=1e-12)
    assert m["front_bias_Z"]["value"] == pytest.approx(shift, abs=1e-12)
    assert m["front_rms_Z"]["pass"] is (shift <= 0.15)
    assert "Martin & Moyce" in m["front_rms_Z"]["definition"]
    assert f"({int((Z <= 3.8).sum())} points)" in m["front_rms_Z"]["definition"]


def test_lobovsky_metrics_against_the_experiment_itself():
    """The experimental series, given back in Pa, m and s, match themselves: zero errors."""
    H, g, rho = 0.3, 9.81, 1000.0
    s = math.sqrt(g / H)
    t = np.linspace(0, 11.5, 40001)
    probes = {"t": t / s}
    for name, f in LOB_PRESSURE.items():
        r = load_reference(f)
        te, pe = (r[k] for k in r)
        probes[name] = np.interp(t, te, pe) * rho * g * H
    for name, files in LOB_LEVEL.items():
        r = load_reference(files[0])
        te, he = (r[k] for k in r)
        probes[name] = np.interp(t, te, he) * H
    m = VALIDATORS["lobovsky"].metrics(_fake_run("lobovsky", probes))
    for name in LOB_PRESSURE:
        # resampled on a grid of 2.9e-4 in t sqrt(g/H) (the record's step is 2.9e-4 too): the crossing
        # moves by less than one step and the peak by less than the change of p over a step
        assert abs(m[f"{name}_impact_time"]["error"]) < 2.9e-4
        assert abs(m[f"{name}_first_peak"]["error"]) < 0.05
    assert m["P1_first_peak"]["pass"] is True and m["P1_first_peak"]["bound"] == 0.30
    # H1 resampled (piecewise linear onto a grid 65x finer than its 0.019 step): errors of order 1e-5
    assert m["H1_rms"]["value"] == pytest.approx(0.0, abs=1e-4)
    # H2-H4 are compared with both experimental series at once (n0 + n1 points); given the first,
    # the error is 0 on its n0 points and the two series' difference on the other n1:
    # RMS = exp_spread sqrt(n1 / (n0 + n1)), up to the resampling (1 %)
    for name in ("H2", "H3", "H4"):
        n0, n1 = (len(next(iter(load_reference(f).values()))) for f in LOB_LEVEL[name])
        want = m[f"{name}_exp_spread"]["value"] * math.sqrt(n1 / (n0 + n1))
        assert m[f"{name}_rms"]["value"] == pytest.approx(want, rel=0.01)


def test_hydrostatic_metrics_of_a_synthetic_oscillation():
    th = 1000 * 9.8 * 0.432
    t = np.arange(0, 3.0 + 1e-9, 0.005)
    p = th * 1.02 + 40 * np.sin(2 * np.pi * 2 * t)  # 2 % high, oscillation amplitude 40 Pa
    m = VALIDATORS["hydrostatic"].metrics(_fake_run("hydrostatic", {"t": t, "p_A": p}))
    # window 1-3 s: 4 whole periods plus the end sample, hence the small tolerances
    assert m["p_A_mean_Pa"]["error"] == pytest.approx(0.02, abs=1e-4)
    assert m["p_A_std_Pa"]["value"] == pytest.approx(40 / math.sqrt(2), rel=1e-2)
    assert m["p_A_peak_to_peak_Pa"]["value"] == pytest.approx(80, rel=1e-6)
    assert m["p_A_mean_Pa"]["pass"] is True
    assert "profile_depth_rms" not in m  # no VTU frames: no profile metrics


def test_running_mean_and_averaged_peak():
    """A rectangular pulse of height A and duration tau, averaged over a width W > tau, peaks at
    A tau / W (exact on a grid where tau and W are whole numbers of samples); a constant record
    is unchanged; a width under two samples leaves the record as it is."""
    t = np.arange(0, 2.0, 0.001)
    p = np.where((t >= 1.0) & (t < 1.004), 7.0, 1.0)  # 4 samples of 7 on a background of 1
    assert M.averaged_peak(t, p, 0.9, 0.5, 0.010) == pytest.approx(1.0 + 6.0 * 4 / 10, rel=1e-12)
    assert M.averaged_peak(t, p, 0.9, 0.5, 0.0) == pytest.approx(7.0)
    tc, pc = M.running_mean(t, np.full_like(t, 3.0), 0.05)
    assert len(tc) == len(t) - 49 and np.allclose(pc, 3.0, rtol=1e-14)
    assert tc[0] == pytest.approx(0.0245, rel=1e-12)  # the centre of the first full window
    assert math.isnan(M.averaged_peak(t, p, float("nan"), 0.5, 0.01))


def test_pressure_probe_with_a_normal_sees_only_its_side_of_the_face():
    """A sensor on top of a box (plane y = 0, normal +y): a loaded wall particle and a fluid
    particle below the plane (the neighbouring face's water) do not count; with no fluid above
    it reads 0 (dry); with one fluid particle above, it reads that particle's pressure carried to
    the probe by the hydrostatic term. Without the normal the same probe averages them all."""
    from emps.outputs.probes import PressureProbe

    class P:
        def __init__(self, x, kind, p):
            self.x, self.kind, self.pressure = np.array(x, float), np.array(kind, np.int8), np.array(p, float)
            self.n_fluid = len(x)

    rho, g, l0 = 1000.0, [0.0, -9.81], 0.01
    below = [[0.01, -0.005], [0.015, -0.02]]  # a wall particle and a fluid particle under the plane
    kinds = [WALL, FLUID]
    loads = [30e3, 30e3]
    top = PressureProbe("P5", [0.0, 0.0], 0.035, l0, rho, g, normal=[0.0, 2.0])
    assert top.sample(P(below, kinds, loads)) == 0.0
    wet = P(below + [[0.0, 0.02]], kinds + [FLUID], loads + [500.0])
    assert top.sample(wet) == pytest.approx(500.0 + rho * 9.81 * 0.02, rel=1e-12)
    assert PressureProbe("P5", [0.0, 0.0], 0.035, l0, rho, g).sample(wet) > 10e3


@pytest.mark.parametrize("d", [2, 3])
def test_main_body_equals_connected_components_of_all_close_pairs(d):
    """The compiled cluster search (a union-find over cells) against the definition computed the
    slow way: every pair closer than the link from a k-d tree, scipy's connected components, the
    largest one (ties: the lower first index). Random clouds from sparse (many clusters and
    ties) to dense (one body), and degenerate sizes; the masks must be equal."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from emps.outputs.probes import main_body

    def reference(x, link):
        pairs = cKDTree(x).query_pairs(link, output_type="ndarray")
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(x), len(x)))
        labels = connected_components(g, directed=False)[1]
        return labels == np.bincount(labels).argmax()

    rng = np.random.default_rng(d)
    for n in (1, 2, 40, 400, 3000):
        for link in (0.02, 0.06, 0.15):
            x = rng.uniform(0.0, 1.0, (n, d)) * np.array([2.0, 1.0, 0.5][:d]) - 0.3
            assert np.array_equal(main_body(x, link), reference(x, link)), (n, link)
    x = np.zeros((5, d))  # points on top of each other: one cluster
    assert main_body(x, 0.01).all()


def test_roughness_of_a_constant_and_of_an_alternating_record():
    """A constant record is not rough (0). A record that alternates +-a from one bin to the next
    (sampled 4 times per bin, so the binning changes nothing) has a 5-bin running mean of +-a/5,
    so its roughness is exactly 0.8 a; a record sampled 20 times per bin and alternating within
    each bin is averaged away by the bins (0 to rounding)."""
    from emps.validation.metrics import roughness

    t = (np.arange(400) + 0.5) * 0.25
    assert roughness(t, np.full(400, 3.0), 0.0, 100.0, 1.0, 5.0) == pytest.approx(0.0, abs=1e-12)
    k = np.floor(t).astype(int)
    p = 3.0 + 0.5 * (-1.0) ** k
    assert roughness(t, p, 0.0, 100.0, 1.0, 5.0) == pytest.approx(0.4, rel=1e-12)
    t = (np.arange(2000) + 0.5) * 0.05
    p = 3.0 + 0.5 * (-1.0) ** np.arange(2000)
    assert roughness(t, p, 0.0, 100.0, 1.0, 5.0) == pytest.approx(0.0, abs=1e-12)
