"""The command line: a short dam break end to end, and every bad input exits 2 with one line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from emps.cli import main
from emps.outputs.vtu import read_vtu_points


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "emps", *args], capture_output=True, text=True, timeout=600)


def test_short_dam_break_end_to_end(tmp_path):
    out = tmp_path / "db"
    r = run_cli("run", "dambreak", "--out", str(out), "--set", "time.end=0.06", "--set", "output.vtu_interval=0.03",
                "--set", "output.snapshot_interval=0.03")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    for key in ("case", "dim", "n_fluid", "n_wall", "n_dummy", "n_out", "steps", "t_end", "wall_time_s",
                "compile_time_s", "particle_steps_per_s", "status", "parameters"):
        assert key in s
    assert s["status"] == "completed" and s["n_fluid"] == 648 and s["dim"] == 2
    assert s["t_end"] == pytest.approx(0.06)
    assert s["parameters"]["time"]["end"] == 0.06
    head = (out / "probes.csv").read_text().splitlines()
    assert head[0] == "t,front,p_B,p_C"
    data = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(0.06)
    assert data[0, 1] == pytest.approx(0.216 - 0.006)  # rightmost particle centre at t = 0
    assert (out / "particles.pvd").exists()
    vtus = sorted((out / "vtu").glob("*.vtu"))
    assert len(vtus) == 3
    pts, fields = read_vtu_points(vtus[-1])
    assert pts.shape[1] == 3 and set(fields) >= {"velocity", "pressure", "number_density", "kind", "id"}
    # each particle's original id, so that it can be followed between frames (none left here)
    first, _ = read_vtu_points(vtus[0])
    ids0 = read_vtu_points(vtus[0])[1]["id"]
    assert fields["id"].dtype.kind == "i" and np.array_equal(np.sort(fields["id"]), np.arange(len(pts)))
    assert np.array_equal(ids0, fields["id"])  # files list particles in that order
    fluid = fields["kind"] == 0
    assert np.abs(pts[fluid] - first[fluid]).max() > 0.01  # the fluid moved...
    assert np.array_equal(pts[~fluid], first[~fluid])  # ...the walls did not: the same id, the same place
    assert len(list((out / "snapshots").glob("*.png"))) == 3


def test_cases_lists_builtins(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert any(line.startswith("dambreak ") for line in out) and any(line.startswith("hydrostatic ") for line in out)


BAD = [
    (["--set", "time.ends=1"], "time.ends"),
    (["--set", "time.end=abc"], "time.end"),
    (["--set", "resolution.l0=-0.01"], "resolution.l0"),
    (["--set", "resolution.l0=0"], "resolution.l0"),
    (["--set", "pressure.model=cubic"], "pressure.model"),
    (["--set", "gradient.model=foo"], "gradient.model"),
    (["--set", "laplacian.model=foo"], "laplacian.model"),
    (["--set", "wall.model=mirror"], "wall.model"),
    (["--set", "neighbours.interval=0"], "neighbours.interval"),
    (["--set", "geometry.fluid.0.max=[2.0, 0.432]"], "geometry.fluid.0"),
    (["--set", "pressure.delta=[1,2]"], "pressure.delta"),
    (["--set", "nothing"], "nothing"),
    (["--set", "bogus.key=1"], "bogus"),
    (["--set", "pressure.smoothing=1"], "pressure.smoothing"),
    (["--set", "probes.0.normal=[0, 1]"], "probes.0"),  # the front probe
    (["--set", "probes.1.normal=[0, 0, 1]"], "probes.1.normal"),
]


@pytest.mark.parametrize("args,key", BAD)
def test_bad_input_exits_2_with_one_line(args, key, capsys, tmp_path):
    code = main(["run", "dambreak", "--quiet", "--out", str(tmp_path), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and key in err, err


def test_bad_case_files(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[time\nend = 1")
    assert main(["run", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "no such built-in case or file" in capsys.readouterr().err
    nogeo = tmp_path / "nogeo.toml"
    nogeo.write_text("[time]\nend = 1.0\n")
    assert main(["run", str(nogeo)]) == 2
    assert "geometry" in capsys.readouterr().err
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    assert main(["run", str(binary)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_unknown_option_exits_2():
    r = run_cli("run", "dambreak", "--bogus")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_unstable_run_exits_1_and_keeps_outputs(tmp_path):
    # a sound speed far too low for the flow: particles are squeezed together and blow up
    out = tmp_path / "u"
    r = run_cli("run", "dambreak", "--quiet", "--out", str(out), "--set", "time.end=0.5",
                "--set", "stability.max_velocity=1.0", "--set", "output.vtu=false", "--set", "output.snapshots=false")
    assert r.returncode == 1
    assert "unstable" in r.stderr and "particle" in r.stderr and "Traceback" not in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "unstable" and "speed" in s["message"]
    assert len((out / "probes.csv").read_text().splitlines()) > 2


def test_bench_writes_json_plot_and_table(tmp_path):
    out = tmp_path / "bench"
    r = run_cli("bench", "--sizes", "0.024", "--radii", "3.5", "2.1", "--threads", "1", "--steps", "5",
                "--warmup", "2", "--walls", "particles", "--out", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "bench.json").read_text())
    rows = data["results"]
    assert [(x["radius"], x["threads"], x["steps"]) for x in rows] == [(3.5, 1, 5), (2.1, 1, 5)]
    for x in rows:
        assert x["particles"] == x["n_fluid"] + x["n_wall"] + x["n_dummy"] and x["loop_s"] > 0
        assert x["particle_steps_per_s"] == pytest.approx(x["particles"] * 5 / x["loop_s"])
    assert (out / "bench.png").stat().st_size > 0
    assert "M p-steps/s" in r.stdout


@pytest.mark.parametrize("args,key", [(["--sizes", "7"], "--sizes"), (["--threads", "999"], "--threads"),
                                      (["--radii", "0.5"], "--radii"), (["--walls", "mirror"], "--walls"),
                                      (["--steps", "0"], "--steps"), (["--sizes", "abc"], "sizes"),
                                      (["--case", "dambreak3d", "--sizes", "0.005"], "--sizes"),
                                      (["--case", "tank"], "--case")])
def test_bench_bad_input_exits_2(args, key, capsys, tmp_path):
    try:
        code = main(["bench", "--out", str(tmp_path), *args])
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and key in err, err


def test_bench_speedups_pair_each_multi_thread_row_with_its_one_thread_row():
    from emps.bench import speedups

    def row(l0, radius, threads, loop_s):
        return {"case": "dambreak", "l0_m": l0, "radius": radius, "wall": "particles", "threads": threads,
                "particles": 100, "loop_s": loop_s}

    rows = [row(0.01, 3.5, 1, 3.0), row(0.01, 3.5, 2, 2.0), row(0.01, 2.1, 2, 1.0), row(0.02, 3.5, 1, 1.0),
            row(0.02, 3.5, 2, 0.8)]
    ups = speedups(rows)
    # the 2.1 row has no 1-thread partner and is left out; the others are 3.0 / 2.0 and 1.0 / 0.8
    assert [(u["l0_m"], u["radius"], u["speedup"]) for u in ups] == [(0.01, 3.5, 1.5), (0.02, 3.5, 1.25)]


def test_host_check_measures_one_ratio_per_round():
    from emps.bench.hostcheck import efficiency

    h = efficiency(threads=1, rounds=3, passes=2)  # one thread against itself: the ratio is timing noise around 1
    assert len(h["rounds"]) == 3 and h["min"] <= h["median"] <= h["max"]
    assert 0.2 < h["median"] < 5.0  # two timings of the same 1-thread work differ by far less than 5x


def test_a_cold_first_run_says_it_is_compiling_first_and_ctrl_c_stops_it(tmp_path):
    """An empty numba cache (NUMBA_CACHE_DIR): the first line the run prints is that it compiles,
    printed before the case is set up (about 1 s after the start here; not asserted: a timing on a
    shared machine), and SIGINT stops the compile at once (exit 130, one line, no traceback, no
    folder left; the bound of 30 s is far below a compile, which held Ctrl-C back for minutes)."""
    import os
    import signal
    import time

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "emps", "run", "dambreak", "--out", str(tmp_path / "run"),
                             "--set", "resolution.l0=0.024"], stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stderr.readline()
    took = time.monotonic() - t0
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    t1 = time.monotonic()
    err = proc.communicate(timeout=60)[1]
    assert line.startswith("compiling the 2D kernels"), (took, line)
    assert proc.returncode == 130 and time.monotonic() - t1 < 30 and "Traceback" not in err, err
    assert not (tmp_path / "run").exists()
