"""The run folder never lies: an existing run is not overwritten without --overwrite, a folder is
locked while a run writes it, it says "running" (with the resolved case) from before the first
step, `validate --from` refuses a run that did not complete, a rejected run leaves no folder; and
the small things of the command line (--version, validate --help, the summary line, run.log and
particles_out.csv agreeing, dt_min_s, emps animate)."""

import json
import os
import subprocess
import sys

import pytest

import emps
from emps.cli import main
from emps.runtime import checkpoint
from emps.runtime.loop import RunLoop

QUICK = ["--set", "resolution.l0=0.024", "--set", "time.end=0.02", "--set", "output.snapshots=false"]


def one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_an_existing_run_is_not_overwritten_without_overwrite(tmp_path, capsys):
    out = tmp_path / "db"
    assert main(["run", "dambreak", "--quiet", "--out", str(out), *QUICK]) == 0
    before = {f: f.read_bytes() for f in out.rglob("*") if f.is_file()}
    for cmd in (["run", "dambreak"], ["validate", "dambreak"]):  # validate runs into the folder too
        assert main([*cmd, "--quiet", "--out", str(out), *QUICK]) == 2
        err = one_line_error(capsys)
        assert str(out) in err and "--overwrite" in err and "completed" in err, err
        assert {f: f.read_bytes() for f in out.rglob("*") if f.is_file()} == before  # untouched
    # --from only reads it (and the run is complete)
    assert main(["validate", "dambreak", "--from", str(out), "--quiet"]) == 0
    assert main(["run", "dambreak", "--quiet", "--out", str(out), *QUICK, "--set", "time.end=0.01", "--overwrite"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["t_end"] == pytest.approx(0.01)
    assert not (out / "validation.json").exists()  # the old run's validation went with it
    assert [ck.name for ck in checkpoint.checkpoint_files(out)] == [f"step_{s['steps']:010d}.npz"]
    # a folder with only probes.csv, or only a checkpoint, holds a run too
    for name in ("probes.csv", "checkpoints/step_0000000005.npz"):
        other = tmp_path / name.replace("/", "_")
        (other / name).parent.mkdir(parents=True)
        (other / name).write_text("x")
        assert main(["run", "dambreak", "--quiet", "--out", str(other), *QUICK]) == 2
        assert "--overwrite" in one_line_error(capsys)


def test_a_locked_folder_is_refused_and_a_stale_lock_taken_over(tmp_path, capsys):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / "run.lock").write_text(f"{live.pid}\n")
        assert main(["run", "dambreak", "--quiet", "--out", str(tmp_path), *QUICK]) == 2
        err = one_line_error(capsys)
        assert f"pid {live.pid}" in err and str(tmp_path) in err
        assert not (tmp_path / "summary.json").exists()
    finally:
        live.kill()
        live.wait()
    # now the pid is dead: its lock is stale and taken over; released at the end
    assert main(["run", "dambreak", "--quiet", "--out", str(tmp_path), *QUICK]) == 0
    assert not (tmp_path / "run.lock").exists()
    # --resume writes into its own folder (no --overwrite needed) but respects a live lock
    assert main(["run", "--resume", str(tmp_path), "--quiet", "--set", "time.end=0.03"]) == 0
    (tmp_path / "run.lock").write_text(f"{os.getppid()}\n")  # a live process: our parent
    assert main(["run", "--resume", str(tmp_path), "--quiet", "--set", "time.end=0.04"]) == 2
    assert f"pid {os.getppid()}" in one_line_error(capsys)


def test_the_folder_says_running_with_its_case_before_the_first_step(tmp_path, monkeypatch):
    seen = {}
    steps = RunLoop._time_loop

    def look(self, bar):
        seen["summary"] = json.loads((self.out / "summary.json").read_text())
        seen["lock"] = (self.out / "run.lock").read_text().split()[0]
        return steps(self, bar)

    monkeypatch.setattr(RunLoop, "_time_loop", look)
    r = emps.run("dambreak", out=tmp_path, overrides={"resolution.l0": 0.024, "time.end": 0.01, "output.vtu": False,
                                                      "output.snapshots": False, "pressure.delta": 0.3})
    s = seen["summary"]
    assert s["status"] == "running" and s["steps"] == 0 and s["pid"] == os.getpid() == int(seen["lock"])
    assert s["parameters"]["pressure"]["delta"] == 0.3 and s["parameters"] == r.summary["parameters"]
    assert r.status == "completed" and json.loads((tmp_path / "summary.json").read_text())["status"] == "completed"


def test_validate_from_refuses_a_run_that_did_not_complete(tmp_path, capsys):
    sim = emps.Simulation(emps.load_case("dambreak", {"resolution.l0": 0.024, "time.end": 0.1, "output.vtu": False,
                                                      "output.snapshots": False}))
    advance = sim.advance_engine

    def then_stop(*a, stop=None, **kw):  # Ctrl-C after the first engine call (the loop's signal flag)
        advance(*a, stop=stop, **kw)
        stop.request()

    sim.advance_engine = then_stop
    assert sim.run(tmp_path, progress=False).status == "interrupted"
    assert main(["validate", "dambreak", "--from", str(tmp_path), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert "interrupted" in err and "did not complete" in err and "--resume" in err
    assert not (tmp_path / "validation.json").exists()
    s = json.loads((tmp_path / "summary.json").read_text())  # a killed run: status running
    s["status"] = "running"
    (tmp_path / "summary.json").write_text(json.dumps(s))
    assert main(["validate", "dambreak", "--from", str(tmp_path), "--quiet"]) == 2
    assert "running or was killed" in one_line_error(capsys)


def test_a_rejected_run_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "new" / "deep"
    assert main(["run", "dambreak", "--quiet", "--out", str(out), *QUICK, "--set", "limits.max_memory_gb=1e-6"]) == 2
    assert "memory" in one_line_error(capsys)
    assert main(["validate", "dambreak", "--quiet", "--out", str(out), *QUICK,
                 "--set", "limits.max_memory_gb=1e-6"]) == 2
    one_line_error(capsys)
    assert main(["run", "dambreak", "--quiet", "--out", str(out), "--set", "time.end=abc"]) == 2
    one_line_error(capsys)
    assert not (tmp_path / "new").exists()
    # a resume of a folder that holds nothing: exit 2, and no folder appears
    assert main(["run", "--resume", str(out), "--quiet"]) == 2
    assert "no usable checkpoint" in one_line_error(capsys) and not (tmp_path / "new").exists()


def test_version_and_validate_help_list_every_validated_case(capsys):
    from emps import __version__
    from emps.validation import VALIDATORS

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"emps {__version__}"
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "dambreak3d" in VALIDATORS and all(name in text for name in VALIDATORS), text


RISING = """
[case]
name = "rising"
[time]
end = 0.2
[fluid]
gravity = [0.0, 30.0]  # upward: the water leaves through the open top, particle by particle
viscosity = 1e-3
[resolution]
l0 = 0.024
[geometry]
tank = [0.24, 0.12]
fluid = [{min = [0.0, 0.0], max = [0.12, 0.12]}]
[output]
probe_interval = 0.01
vtu = false
snapshots = false
[stability]
max_out_fraction = 1.0
"""


def test_particles_out_summary_line_and_the_same_step_in_run_log_and_csv(tmp_path, capsys):
    case = tmp_path / "rising.toml"
    case.write_text(RISING)
    assert main(["run", str(case), "--out", str(tmp_path / "r")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["n_out"] > 10 and f"{s['n_out']} splash particles left the domain" in line and " out ->" not in line
    rows = (tmp_path / "r" / "particles_out.csv").read_text().splitlines()[1:]
    csv = {int(r.split(",")[2]): int(r.split(",")[0]) for r in rows}
    log = {}
    for ln in (tmp_path / "r" / "run.log").read_text().splitlines():
        if "left the domain" in ln:  # "... step N t=...: fluid particle P left the domain ..."
            log[int(ln.split("fluid particle ")[1].split()[0])] = int(ln.split(" step ")[1].split()[0])
    assert len(csv) == s["n_out"] and log == csv
    assert len(set(csv.values())) > 3  # they left at different steps (a log of the engine call's end would differ)


def test_dt_min_leaves_out_the_steps_shortened_to_land_on_an_output_time(tmp_path):
    # a fixed step of 1e-4 s and probes every 0.00525 s: every probe time is reached by a shortened
    # step (0.25e-4 s and others); every other step is exactly 1e-4 s
    r = emps.run("dambreak", out=tmp_path / "f", overrides={
        "resolution.l0": 0.024, "time.end": 0.03, "time.fixed_step": 1e-4, "output.probe_interval": 0.00525,
        "output.vtu": False, "output.snapshots": False})
    assert r.summary["steps"] > 300 and r.summary["dt_min_s"] == 1e-4 and r.summary["dt_max_s"] == 1e-4
    # adaptive: the physical step varies by the speed only (c = 20 m/s, u < 2 m/s here)
    r = emps.run("dambreak", out=tmp_path / "a", overrides={
        "resolution.l0": 0.024, "time.end": 0.1, "output.probe_interval": 0.0049, "output.vtu": False,
        "output.snapshots": False})
    assert 20 / 22 < r.summary["dt_min_s"] / r.summary["dt_max_s"] <= 1


def test_emps_animate_makes_a_file_from_the_vtu_frames(tmp_path, capsys):
    over = ["--set", "output.vtu_interval=0.01", "--set", "output.animation=false"]
    assert main(["run", "dambreak", "--quiet", "--out", str(tmp_path), *QUICK, *over]) == 0
    assert not list(tmp_path.glob("animation.*"))
    assert main(["animate", str(tmp_path), "--out", str(tmp_path / "a.gif")]) == 0
    assert (tmp_path / "a.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert main(["animate", str(tmp_path / "nothing")]) == 2


def test_a_run_makes_its_animation_and_a_failure_is_a_note(tmp_path, monkeypatch):
    from emps.outputs import animation as anim

    over = {"resolution.l0": 0.024, "time.end": 0.02, "output.vtu_interval": 0.01, "output.snapshots": False,
            "output.animation": True}
    r = emps.run("dambreak", out=tmp_path / "a", overrides=over)
    assert r.status == "completed" and r.summary["animation"]
    assert (tmp_path / "a" / r.summary["animation"]).stat().st_size
    calls = []

    def broken(run_dir, path=None, fps=10.0):
        calls.append(run_dir)
        raise RuntimeError("no encoder")

    monkeypatch.setattr(anim, "write_animation", broken)
    r = emps.run("dambreak", out=tmp_path / "b", overrides=over)
    assert calls and r.status == "completed" and r.exit_code == 0 and r.summary["animation"] is None
    assert "animation could not be made" in r.summary["message"] and "no encoder" in r.summary["message"]
    emps.run("dambreak", out=tmp_path / "c", overrides={**over, "output.vtu": False})  # no frames: none
    emps.run("dambreak", out=tmp_path / "d", overrides={**over, "output.animation": False})  # switched off
    assert len(calls) == 1
