"""`emps sweep` on local processes and on a real Dask LocalCluster, resuming, bad input; and
`emps validate` end to end on a short run."""

import csv
import json
import subprocess
import sys

import pytest

from emps.case.schema import CaseError
from emps.cli import main
from emps.validation.sweep import parse_params, read_sweep_csv, sweep

# a coarse, short hydrostatic tank (10 x 9 fluid particles, 0.05 s): a few seconds per variant
#: (the hydrostatic case ships the linear law: the sweeps over Delta take the hyperbolic one)
SHORT = ["time.end=0.05", "resolution.l0=0.048", "output.vtu=false", "output.snapshots=false",
         "pressure.model=hyperbolic"]


def test_parse_params():
    assert parse_params(["pressure.delta=0.15,0.25", "pressure.model=linear,hyperbolic"]) == [
        ("pressure.delta", [0.15, 0.25]), ("pressure.model", ["linear", "hyperbolic"])]
    # a list value keeps its commas
    assert parse_params(["geometry.fluid.0.max=[0.3,0.6],[0.2, 0.4]"]) == [
        ("geometry.fluid.0.max", [[0.3, 0.6], [0.2, 0.4]])]


BAD_PARAMS = [
    (["--param", "pressure.delta"], "pressure.delta"),
    (["--param", "pressure.delta="], "pressure.delta"),
    (["--param", "pressure.delta=0.1,,0.2"], "pressure.delta"),
    (["--param", "pressure.delta=0.1,0.1"], "repeated"),
    (["--param", "=0.1,0.2"], "not a dotted key"),
    (["--param", "pressure.delta=0.1", "--param", "pressure.delta=0.2"], "twice"),
    (["--param", "pressure.delta=0.1,-1"], "pressure.delta"),
    (["--param", "pressure.deltas=0.1,0.2"], "pressure.deltas"),
    (["--param", "pressure.model=linear,cubic"], "pressure.model"),
    ([], "--param"),
    (["--param", "pressure.delta=0.1", "--workers", "0"], "--workers"),
    (["--param", "pressure.delta=0.1", "--set", "time.end=-1"], "time.end"),
]


@pytest.mark.parametrize("args,key", BAD_PARAMS)
def test_bad_sweep_input_exits_2_with_one_line(args, key, capsys, tmp_path):
    code = main(["sweep", "hydrostatic", "--quiet", "--out", str(tmp_path / "s"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and key in err, err
    assert not (tmp_path / "s" / "sweep.csv").exists()  # nothing ran


def test_bad_validate_input_exits_2(capsys, tmp_path, monkeypatch):
    import emps.validation.sweep as sw

    monkeypatch.chdir(tmp_path)  # the default output folders are relative: nothing may appear there

    monkeypatch.setattr(sw, "CONNECT_TIMEOUT_S", 1.0)  # nothing listens on port 1: fail fast
    for args, key in ((["validate", "nosuchcase"], "no validation"),
                      (["validate", "dambreak", "--from", str(tmp_path)], "summary.json"),
                      (["validate", "dambreak", "--from", str(tmp_path), "--set", "time.end=1"], "--set"),
                      (["validate", "dambreak", "--set", "time.end=0"], "time.end"),
                      (["sweep", "hydrostatic", "--param", "pressure.delta=0.1", "--set", "pressure.model=hyperbolic",
                        "--scheduler", "tcp://127.0.0.1:1"],
                       "--scheduler")):
        assert main([*args, "--quiet"]) == 2, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and key in err, err
    assert not (tmp_path / "sweeps").exists() and not (tmp_path / "runs").exists()  # refused before writing


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_local_sweep_and_resume(tmp_path):
    out = tmp_path / "sw"
    res = sweep("hydrostatic", ["pressure.delta=0.15,0.35"], SHORT, out=out, workers=2, progress=False)
    assert res.ok and len(res.ran) == 2
    rows = _rows(out / "sweep.csv")
    assert [r["pressure.delta"] for r in rows] == ["0.15", "0.35"]
    assert all(r["status"] == "completed" and r["resumed"] == "false" for r in rows)
    assert all(float(r["wall_time_s"]) > 0 for r in rows)
    # the validation metrics are columns, with the theory's error where there is one
    assert all(float(r["p_A_mean_Pa"]) > 0 and r["p_A_mean_Pa_error"] != "" for r in rows)
    for r in rows:
        s = json.loads((out / r["variant"] / "summary.json").read_text())
        assert s["threads"] == 1 and s["parameters"]["pressure"]["delta"] == float(r["pressure.delta"])
    assert (out / "plots" / "p_A.png").exists() and (out / "plots" / "metrics_vs_pressure.delta.png").exists()
    stamp = {r["variant"]: (out / r["variant"] / "summary.json").stat().st_mtime_ns for r in rows}

    # a third value: only the new variant runs, the two completed ones are read back
    res = sweep("hydrostatic", ["pressure.delta=0.15,0.25,0.35"], SHORT, out=out, workers=2, progress=False)
    rows2 = read_sweep_csv(out / "sweep.csv")
    assert [r["pressure.delta"] for r in rows2] == ["0.15", "0.25", "0.35"]
    assert [r["resumed"] for r in rows2] == ["true", "false", "true"]
    assert res.ran == [str(out / "pressure.delta=0.25")]
    for v, t in stamp.items():
        assert (out / v / "summary.json").stat().st_mtime_ns == t  # not run again
    old = {r["variant"]: r["p_A_mean_Pa"] for r in rows}
    assert all(old[r["variant"]] == r["p_A_mean_Pa"] for r in rows2 if r["variant"] in old)

    # another --set changes every variant's parameters: nothing is resumed
    res = sweep("hydrostatic", ["pressure.delta=0.15"], SHORT + ["fluid.density=999.0"], out=out, workers=1,
                progress=False)
    assert res.ran == [str(out / "pressure.delta=0.15")]


def test_sweep_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    local = sweep("hydrostatic", ["pressure.delta=0.15,0.35"], SHORT, out=tmp_path / "local", workers=2,
                  progress=False, plots=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        res = sweep("hydrostatic", ["pressure.delta=0.15,0.35"], SHORT, out=tmp_path / "dask",
                    scheduler=cluster.scheduler_address, progress=False)
    assert res.ok and len(res.ran) == 2
    rows = _rows(tmp_path / "dask" / "sweep.csv")
    assert [r["pressure.delta"] for r in rows] == ["0.15", "0.35"]
    # the runs are deterministic: the cluster gives the local processes' numbers exactly
    assert local.ok
    assert [r["p_A_mean_Pa"] for r in rows] == [r["p_A_mean_Pa"] for r in _rows(tmp_path / "local" / "sweep.csv")]
    for r in rows:
        assert json.loads((tmp_path / "dask" / r["variant"] / "summary.json").read_text())["threads"] == 1


def test_validate_end_to_end_and_from(tmp_path):
    out = tmp_path / "v"
    r = subprocess.run([sys.executable, "-m", "emps", "validate", "hydrostatic", "--quiet", "--out", str(out),
                        "--set", "time.end=0.3", "--set", "resolution.l0=0.048", "--set", "output.vtu_interval=0.1",
                        "--set", "output.snapshots=false"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "validation.json").read_text())
    assert doc["case"] == "hydrostatic" and doc["status"] == "completed"
    m = doc["metrics"]
    assert {"p_A_mean_Pa", "p_A_std_Pa", "profile_depth_rms", "profile_bottom_rms", "particles_rms"} <= set(m)
    assert all(v["definition"] and "unit" in v for v in m.values())
    assert m["p_A_mean_Pa"]["reference"] == pytest.approx(1000 * 9.8 * 0.432)
    report = (out / "report.md").read_text()
    for png in ("p_A.png", "p_A_zoom.png", "profiles.png"):
        assert f"(plots/{png})" in report and (out / "plots" / png).exists()
    # --from reads the run back into another folder and gives the same metrics
    assert main(["validate", "hydrostatic", "--from", str(out), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    again = json.loads((tmp_path / "again" / "validation.json").read_text())["metrics"]
    assert again == m
    with pytest.raises(CaseError, match="not 'dambreak'"):
        from emps.validation import validate

        validate("dambreak", from_run=out)


@pytest.mark.parametrize("case", ["dambreak", "koshizuka_oka", "lobovsky"])
def test_every_validated_case_runs_and_reports(case, tmp_path):
    """Each built-in validation case for a few steps, coarse: metrics and report are written (the
    front has not moved far enough to be compared; its figures are null, not made up)."""
    from emps.validation import validate

    res = validate(case, out=tmp_path, overrides={"time.end": 0.004,
                                                  "resolution.l0": 0.04 if case == "lobovsky" else 0.024,
                                                  "output.vtu": False, "output.snapshots": False})
    assert res.status == "completed"
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["metrics"] and (tmp_path / "report.md").exists()
    if case == "dambreak":  # only the T = 0 point is in range: the front starts l0/2 inside the column
        assert doc["metrics"]["front_rms_Z"]["value"] == pytest.approx(0.012 / 0.216, rel=1e-9)
    if case == "lobovsky":  # no impact yet: null, and the bound is not met
        assert doc["metrics"]["P1_first_peak"]["value"] is None and doc["metrics"]["P1_first_peak"]["pass"] is False


def test_dask_is_an_optional_extra_loaded_only_by_scheduler(tmp_path, capsys, monkeypatch):
    # the default install has no Dask: pyproject lists it only in the [dask] extra
    import tomllib
    from pathlib import Path

    proj = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"]
    assert not any(d.startswith("distributed") or d.startswith("dask") for d in proj["dependencies"])
    assert any(d.startswith("distributed") for d in proj["optional-dependencies"]["dask"])
    assert not any("distributed" in d or "dask" in d for d in proj["optional-dependencies"]["test"])
    # importing the command line and the sweep loads no Dask (a fresh interpreter)
    r = subprocess.run([sys.executable, "-c", "import sys, emps.cli, emps.validation.sweep; "
                        "print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
    # without Dask, --scheduler is refused in one line that says how to install it
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    code = main(["sweep", "hydrostatic", "--quiet", "--out", str(tmp_path / "s"), "--param", "pressure.delta=0.1",
                 "--set", "pressure.model=hyperbolic", "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--scheduler" in err and 'pip install -e ".[dask]"' in err and "--workers" in err, err
    assert not (tmp_path / "s").exists()
