"""The wave validators (validation/wavecases.py) fed with the theory itself: the linear waves and
the solitary wave they compare with, given back as probe records, give zero errors; scaled ones
give the scale."""

import math

import numpy as np
import pytest

import emps
from emps.validation import VALIDATORS
from emps.validation import waves as W
from emps.validation.rundata import RunData
from emps.validation.wavecases import ramp_envelope


def _fake_run(case_name, probes, overrides=None):
    case = emps.load_case(case_name, overrides)
    return RunData(run_dir=None, case=case, summary={"status": "completed"}, probes=probes)


def _linear_records(v, case, scale=1.0):
    """Linear piston waves at the case's gauges, their envelope carried at the group speed."""
    rd = _fake_run("wavemaker", {"t": np.zeros(1)})
    s = v.setup(rd)
    t = np.arange(0.0, case.time.end + 1e-9, case.output.probe_interval)
    probes = {"t": t}
    for g in s["gauges"]:
        tau = t - s["start"]
        env = ramp_envelope(tau - (g["x"] - s["xp"]) / s["cg"], s["ramp"])
        phase = 2 * np.pi * tau / s["T"] - s["k"] * (g["x"] - s["xp"])
        probes[g["name"]] = s["h"] + scale * s["H"] / 2 * env * np.cos(phase)
    return probes, v.setup(_fake_run("wavemaker", probes))


@pytest.mark.parametrize("scale", [1.0, 1.05, 0.85])
def test_wavemaker_metrics_of_linear_theory_itself(scale):
    v = VALIDATORS["wavemaker"]
    case = emps.load_case("wavemaker")
    probes, s = _linear_records(v, case, scale)
    # the setting: kh, H, windows of several waves at every gauge
    assert s["kh"] == pytest.approx(0.8254, abs=2e-3)
    assert s["H"] == pytest.approx(0.035 * W.piston_height_ratio(s["kh"]), rel=1e-12)
    assert all(g["t1"] - g["t0"] > 4 * s["T"] for g in s["gauges"])
    m = v.metrics(_fake_run("wavemaker", probes))
    # heights from zero crossings of records sampled at 5 ms: exact to the parabola's refinement
    assert m["height_m"]["error"] == pytest.approx(scale - 1.0, abs=1e-4)
    assert m["height_at_paddle_m"]["error"] == pytest.approx(scale - 1.0, abs=1e-4)
    assert m["height_at_paddle_m"]["pass"] is (abs(scale - 1.0) <= 0.10)
    assert m["damping_per_m"]["value"] == pytest.approx(0.0, abs=1e-3)  # (the heights agree to 1e-4)
    assert abs(m["period_s"]["error"]) < 1e-4 and m["period_s"]["pass"]  # (the filter: 5e-5)
    assert m["wavelength_phase_m"]["error"] == pytest.approx(0.0, abs=1e-6)
    assert m["wavelength_dispersion_m"]["error"] == pytest.approx(0.0, abs=2e-4)  # (of the period)
    for g in s["gauges"]:
        assert m[f"{g['name']}_height_harmonic_m"]["error"] == pytest.approx(scale - 1.0, abs=1e-4)
        assert m[f"{g['name']}_n_waves"]["value"] >= 4


def _solitary_records(v, scale=1.0, runup_scale=1.0):
    rd = _fake_run("solitary_runup", {"t": np.zeros(1)})
    s = v.setup(rd)
    t = np.arange(0.0, 6.0 + 1e-9, 0.005)
    probes = {"t": t}
    for name, x in s["flat"]:
        probes[name] = s["d"] + W.solitary_eta(x, t, scale * s["H"], s["d"], s["g"], x0=s["xp"],
                                               t0=s["start"] + s["T"] / 2)
    R = s["d"] * W.synolakis_runup(scale * s["H"] / s["d"], s["cot"])
    probes[s["runup_probe"]] = runup_scale * R * np.exp(-((t - 4.8) / 0.3) ** 2) - 0.01 * (t < 0.1)
    return probes, s, R


@pytest.mark.parametrize("scale,runup_scale", [(1.0, 1.0), (0.9, 1.1), (0.9, 0.8)])
def test_solitary_runup_metrics_of_the_theory_itself(scale, runup_scale):
    v = VALIDATORS["solitary_runup"]
    probes, s, R = _solitary_records(v, scale, runup_scale)
    assert s["cot"] == pytest.approx(3.0, rel=1e-9) and s["d"] == pytest.approx(0.2, abs=1e-12)
    assert len(s["flat"]) == 3
    m = v.metrics(_fake_run("solitary_runup", probes))
    for name, _ in s["flat"]:
        assert m[f"{name}_height_m"]["error"] == pytest.approx(scale - 1.0, abs=1e-4)
    # a wave of height 0.9 H travels at sqrt(g (d + 0.9 H)): the reference is the measured height's
    assert m["celerity_m_s"]["error"] == pytest.approx(0.0, abs=2e-5)  # crest times refined between 5 ms rows
    assert m["celerity_m_s"]["value"] == pytest.approx(math.sqrt(s["g"] * (s["d"] + scale * s["H"])), rel=1e-6)
    assert m["incident_height_m"]["value"] == pytest.approx(scale * s["H"], rel=1e-4)
    assert m["runup_m"]["value"] == pytest.approx(runup_scale * R, rel=1e-3)  # (low-passed at 4 Hz)
    assert m["runup_raw_max_m"]["value"] == pytest.approx(runup_scale * R, rel=1e-9)
    assert m["runup_m"]["error"] == pytest.approx(runup_scale - 1.0, abs=1e-3)
    assert m["runup_m"]["pass"] is (abs(runup_scale - 1.0) <= 0.15)
    assert m["runup_at_rest_m"]["value"] == pytest.approx(-0.01)
    assert m["breaking_limit_H_over_d"]["value"] == pytest.approx(0.818 * 3 ** (-10 / 9))
    assert m["incident_over_breaking_limit"]["value"] < 1


def test_reports_are_written(tmp_path):
    """validate_run writes validation.json and report.md with the figures of both cases."""
    from emps.validation import validate_run

    v = VALIDATORS["wavemaker"]
    probes, _ = _linear_records(v, emps.load_case("wavemaker"))
    res = validate_run(_fake_run("wavemaker", probes), v, tmp_path / "wm")
    assert (tmp_path / "wm" / "validation.json").exists() and res.metrics["height_at_paddle_m"]["pass"]
    assert {p.name for p in (tmp_path / "wm" / "plots").iterdir()} == {"gauges.png", "height.png"}
    v = VALIDATORS["solitary_runup"]
    probes, _, _ = _solitary_records(v)
    res = validate_run(_fake_run("solitary_runup", probes), v, tmp_path / "sr")
    assert res.metrics["runup_m"]["pass"]
    assert {p.name for p in (tmp_path / "sr" / "plots").iterdir()} == {"gauges.png", "runup.png", "height.png"}
    assert "Synolakis" in (tmp_path / "sr" / "report.md").read_text()


# -- coarse smoke runs (l0 = 0.02 m, the first seconds; the full runs are slow tests) ----------------
COARSE = {"resolution.l0": 0.02, "output.vtu": False, "output.snapshots": False, "output.animation": False}


@pytest.mark.slow  # (11-13 s each: the default suite is at its 10-minute budget)
def test_wavemaker_coarse_run_makes_waves(tmp_path):
    """The paddle starts at 0.2 s; by 1.3 s the first ramped waves have passed the first gauge
    (0.3 m from the paddle): it reads more than a quarter of the theory's H from trough to crest."""
    from emps.validation import validate

    res = validate("wavemaker", out=tmp_path, overrides={**COARSE, "time.end": 1.3}, report=False)
    rd = RunData.load(tmp_path)
    s = VALIDATORS["wavemaker"].setup(rd)
    g1 = rd.probes["G1"][rd.probes["t"] <= 0.2]
    assert res.status == "completed" and abs(g1 - s["h"]).max() < 0.2 * s["H"]  # still before the paddle moves
    assert np.ptp(rd.probes["G1"]) > 0.25 * s["H"]


@pytest.mark.slow  # (11-13 s each: the default suite is at its 10-minute budget)
def test_solitary_coarse_run_reaches_the_first_gauge(tmp_path):
    """Goring's crest passes the paddle's face at 0.2 + T/2 = 1.77 s and the first gauge (0.5 m on)
    at about 2.1 s: the coarse run's crest there is at least half the target height."""
    from emps.validation import validate

    res = validate("solitary_runup", out=tmp_path, overrides={**COARSE, "time.end": 2.3}, report=False)
    assert res.status == "completed"
    assert res.metrics["G1_height_m"]["value"] > 0.5 * res.metrics["G1_height_m"]["reference"]
    assert 1.9 < res.metrics["G1_crest_time_s"]["value"] < 2.3


@pytest.mark.parametrize("case,setting,key", [
    ("wavemaker", {"motion": []}, "motion"),
    ("solitary_runup", {"motion": []}, "motion"),
    ("solitary_runup", {"probes": [{"name": "G1", "kind": "level", "point": [0.64]}]}, "probes"),
])
def test_a_case_the_validation_cannot_read_is_refused_before_the_run(case, setting, key, tmp_path):
    from emps.validation import validate

    with pytest.raises(emps.CaseError, match=rf"key '{key}'"):
        validate(case, out=tmp_path / "out", overrides=setting)
    assert not (tmp_path / "out").exists()
