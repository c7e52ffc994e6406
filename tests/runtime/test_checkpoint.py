"""Checkpoints and resume: a run stopped anywhere and resumed is bit-identical to one done in one go.

A SIGKILL is emulated in-process by stopping a run at a step (``time.max_steps``) and deleting the
checkpoint it wrote there: the folder then holds outputs written after its last checkpoint, as a
killed run's does. A real SIGKILL, SIGINT and SIGTERM are sent to subprocesses in test_signals.py.
"""

import json
import zipfile

import numpy as np
import pytest

import emps
from emps.case.schema import CaseError
from emps.cli import main
from emps.runtime import checkpoint

SMALL = {"resolution.l0": 0.024, "time.end": 0.1, "output.snapshot_interval": 0.03}


def final_state(folder):
    return checkpoint.load(checkpoint.checkpoint_files(folder)[-1])


def assert_same_run(a, b):
    """Probes (file text and full-precision arrays) and the whole final state are identical."""
    assert (a.out / "probes.csv").read_text() == (b.out / "probes.csv").read_text()
    assert set(a.probes) == set(b.probes)
    for k in a.probes:
        assert np.array_equal(a.probes[k], b.probes[k]), k
    sa, sb = final_state(a.out), final_state(b.out)
    assert set(sa.arrays) == set(sb.arrays)
    for k in sa.arrays:
        assert np.array_equal(sa.arrays[k], sb.arrays[k]), k
    for k in ("t", "steps", "umax", "counts", "dt_min", "dt_max", "neighbours"):
        assert sa.meta[k] == sb.meta[k], k
    for k in ("steps", "t_end", "n_out", "particles_out", "dt_min_s", "dt_max_s"):
        assert a.summary[k] == b.summary[k], k
    assert a.summary["derived"]["neighbour_builds"] == b.summary["derived"]["neighbour_builds"]
    assert a.summary["derived"]["neighbour_early_builds"] == b.summary["derived"]["neighbour_early_builds"]
    va, vb = sorted((a.out / "vtu").glob("*.vtu")), sorted((b.out / "vtu").glob("*.vtu"))
    assert [f.name for f in va] == [f.name for f in vb]
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(va, vb))
    assert (a.out / "particles.pvd").read_text() == (b.out / "particles.pvd").read_text()
    assert (a.out / "particles_out.csv").read_text() == (b.out / "particles_out.csv").read_text()
    assert sorted(f.name for f in (a.out / "snapshots").glob("*.png")) == \
        sorted(f.name for f in (b.out / "snapshots").glob("*.png"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    # checkpoints every 50 steps: they change nothing in the run (test_checkpoint_files... looks at them)
    return emps.run("dambreak", out=tmp_path_factory.mktemp("ref"), overrides={**SMALL, "checkpoint.every_steps": 50})


def killed_at(folder, stop, every, case="dambreak", overrides=SMALL):
    """A run stopped after ``stop`` steps with checkpoints every ``every`` steps, as if killed there."""
    r = emps.run(case, out=folder, overrides={**overrides, "time.max_steps": stop, "checkpoint.every_steps": every})
    assert r.status == "completed" and r.summary["steps"] == stop
    files = checkpoint.checkpoint_files(folder)
    assert int(files[-1].stem[5:]) == stop
    files[-1].unlink()  # SIGKILL: the checkpoint at the stop was never written
    return r


@pytest.mark.parametrize("stop,every", [(250, 100), (7, 5)])
def test_resume_after_kill_is_bit_identical(reference, tmp_path, stop, every):
    # 250: between checkpoints (resumes from 200) and in the middle of a neighbour-list interval;
    # 7: from step 5, before the first probe row after t = 0
    killed = killed_at(tmp_path, stop, every)
    last = (stop - 1) // every * every
    assert len(killed.probes["t"]) > len(final_state(tmp_path).arrays["probe_rows"]) or stop < 20
    assert int(checkpoint.checkpoint_files(tmp_path)[-1].stem[5:]) == last
    resumed = emps.resume(tmp_path, overrides={"time.max_steps": 0})
    assert resumed.status == "completed" and resumed.summary["resumed_at_steps"] == [last]
    assert_same_run(reference, resumed)


def test_extend_a_finished_run(reference, tmp_path):
    # a completed run resumed with a later end time goes on exactly as if it had been asked for
    # the later end from the start (0.05 s is a probe time, where the first run's last step landed)
    short = emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.05})
    resumed = emps.resume(tmp_path, overrides={"time.end": 0.1})
    assert resumed.summary["resumed_at_steps"] == [short.summary["steps"]]
    for k in reference.probes:
        assert np.array_equal(reference.probes[k], resumed.probes[k]), k
    assert (reference.out / "probes.csv").read_text() == (resumed.out / "probes.csv").read_text()
    ra, rb = final_state(reference.out), final_state(resumed.out)
    for k in ("x", "u", "kind", "pressure", "number_density", "x_ref"):
        assert np.array_equal(ra.arrays[k], rb.arrays[k]), k


RISING = {
    "case": {"name": "rising", "dim": 2},
    "time": {"end": 0.2},
    "fluid": {"gravity": [0.0, 30.0], "viscosity": 1e-3},  # upward: the water leaves through the open top
    "resolution": {"l0": 0.024},
    "geometry": {"tank": [0.24, 0.12], "fluid": [{"min": [0.0, 0.0], "max": [0.12, 0.12]}]},
    "probes": [{"name": "p", "kind": "pressure", "point": [0.06, 0.0]}],
    "output": {"probe_interval": 0.01, "vtu": False, "snapshots": False},
    "stability": {"max_out_fraction": 1.0},
}


def test_resume_with_particles_leaving_between_list_builds(tmp_path):
    ref = emps.run(emps.load_case(RISING), out=tmp_path / "ref")
    log = ref.summary["particles_out"]
    assert ref.summary["n_out"] == ref.summary["n_fluid"] > 10  # all of it left, at many different steps
    steps_out = sorted({e["step"] for e in log})
    assert len(steps_out) > 3
    # stop a few steps after the first particles left, and resume from a checkpoint taken while
    # particles that were fluid at the last list build are already out
    stop = steps_out[len(steps_out) // 2] + 3
    every = stop - 2
    case = emps.load_case(RISING, {"time.max_steps": stop, "checkpoint.every_steps": every})
    emps.run(case, out=tmp_path / "k")
    checkpoint.checkpoint_files(tmp_path / "k")[-1].unlink()
    ck = checkpoint.latest(tmp_path / "k")
    assert ck.steps == every and ck.meta["neighbours"]["steps_since"] > 0
    assert any(e["step"] >= ck.steps - ck.meta["neighbours"]["steps_since"] for e in
               [{"step": int(s)} for s in ck.arrays["out_step"]])
    resumed = emps.resume(tmp_path / "k", overrides={"time.max_steps": 0})
    assert resumed.summary["particles_out"] == log
    assert (ref.out / "probes.csv").read_text() == (resumed.out / "probes.csv").read_text()
    assert (ref.out / "particles_out.csv").read_text() == (resumed.out / "particles_out.csv").read_text()
    for k in ("x", "u", "kind", "pressure"):
        assert np.array_equal(final_state(ref.out).arrays[k], final_state(resumed.out).arrays[k])


def test_checkpoint_files_are_plain_npz_and_only_the_last_two_are_kept(reference):
    tmp_path = reference.out
    files = checkpoint.checkpoint_files(tmp_path)
    assert [int(f.stem[5:]) for f in files] == [400, 446]  # 446 steps in all: the last periodic one and the end
    assert not list((tmp_path / "checkpoints").glob(".*"))  # no temporary file left
    with np.load(files[-1], allow_pickle=False) as z:  # loads without pickle
        names = set(z.files)
        assert all(z[k].dtype != object for k in z.files)
    assert {"meta", "x", "u", "kind", "pressure", "number_density", "x_ref", "probe_rows", "pvd_times"} <= names
    assert zipfile.ZipFile(files[-1]).testzip() is None
    meta = checkpoint.read_meta(files[-1])
    assert meta["steps"] == 446 and meta["parameters"]["resolution"]["l0"] == 0.024
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["checkpoint"] == "checkpoints/step_0000000446.npz"


def test_a_fresh_run_clears_old_checkpoints(tmp_path):
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.03, "checkpoint.every_steps": 40})
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.01})
    assert [int(f.stem[5:]) for f in checkpoint.checkpoint_files(tmp_path)] == [final_state(tmp_path).steps]
    assert final_state(tmp_path).t == pytest.approx(0.01)


def test_resume_refuses_a_changed_case_and_a_missing_checkpoint(tmp_path, capsys):
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.02})
    assert main(["run", "--resume", str(tmp_path), "--quiet", "--set", "pressure.delta=0.2"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "pressure.delta" in err and "resume" in err
    assert main(["run", "hydrostatic", "--resume", str(tmp_path), "--quiet"]) == 2  # another case
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main(["run", "--resume", str(tmp_path / "nothing"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no usable checkpoint" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "--resume", str(tmp_path), "--out", str(tmp_path), "--quiet"]) == 2
    assert main(["run", "--quiet"]) == 2  # neither a case nor --resume
    # the same case by name, extended: allowed
    assert main(["run", "dambreak", "--resume", str(tmp_path), "--quiet", "--set", "resolution.l0=0.024",
                 "--set", "time.end=0.03", "--set", "output.snapshot_interval=0.03"]) == 0


def test_damaged_newest_checkpoint_falls_back_to_the_older_one(tmp_path):
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.05, "checkpoint.every_steps": 100})
    files = checkpoint.checkpoint_files(tmp_path)
    files[-1].write_bytes(files[-1].read_bytes()[:1000])  # as if damaged on disk
    assert checkpoint.latest(tmp_path).path == files[-2]
    files[-2].write_bytes(b"not a zip")
    with pytest.raises(CaseError, match="no usable checkpoint"):
        checkpoint.latest(tmp_path)


def test_unstable_run_writes_last_outputs_and_a_final_checkpoint(tmp_path):
    r = emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.5, "stability.max_velocity": 1.0})
    assert r.status == "unstable" and r.exit_code == 1
    m = r.summary["message"]
    step = r.summary["steps"]
    assert f"step {step} " in m and "fluid particle" in m and "within re" in m and "nearest" in m
    ck = final_state(tmp_path)
    assert ck.steps == step and str(ck.path) in m
    assert ck.arrays["probe_rows"][-1, 0] == r.summary["t_end"]  # the last probe row is at the failing step
    assert r.probes["t"][-1] == r.summary["t_end"]
    speed = np.sqrt((ck.arrays["u"] ** 2).sum(axis=1))
    assert speed.max() > 1.0  # the state that went over the bound is the one saved


def _advance_then(sim, monkeypatch, at_step, act):
    """Hook ``sim.advance_engine`` so that the run stops at step ``at_step`` and ``act()`` changes
    the state there, as if the step had produced it."""
    advance = sim.advance_engine

    def hooked(t_stop, max_steps=2**62, **kw):
        if sim.steps < at_step:
            advance(t_stop, max_steps=min(max_steps, at_step - sim.steps), **kw)
            if sim.steps == at_step:
                act()
        else:
            advance(t_stop, max_steps=max_steps, **kw)

    monkeypatch.setattr(sim, "advance_engine", hooked)


def test_nan_stops_the_run_naming_step_particle_and_neighbourhood(tmp_path, monkeypatch):
    sim = emps.Simulation(emps.load_case("dambreak", SMALL))
    slot = [40]

    def nan_velocity():  # particle 40 gets a NaN velocity at step 30
        slot[0] = sim.particles.slots_in_input_order()[40]  # the stepper re-sorts the fluid
        sim.particles.u[slot[0], 0] = np.nan
        sim.engine.clock["umax"] = float("nan")  # what the corrector gives when a speed is NaN

    _advance_then(sim, monkeypatch, 30, nan_velocity)
    r = sim.run(tmp_path, progress=False)
    m = r.summary["message"]
    assert r.status == "unstable" and r.summary["steps"] == 30
    assert m.startswith("step 30 (t = ") and "fluid particle 40 at (" in m and "NaN velocity" in m
    assert "particles within re (" in m and "nearest: " in m
    ck = final_state(tmp_path)
    assert ck.steps == 30 and np.isnan(ck.arrays["u"][slot[0], 0])
    assert (tmp_path / "vtu" / "particles_00001.vtu").exists()  # the last output, beside the one at t = 0
    assert (tmp_path / "snapshots" / "snapshot_0001.png").exists()


def test_nan_position_is_unstable_not_a_particle_out(tmp_path, monkeypatch):
    sim = emps.Simulation(emps.load_case("dambreak", SMALL))

    def nan_position():
        sim.particles.x[sim.particles.slots_in_input_order()[7]] = np.nan  # the stepper re-sorts the fluid

    _advance_then(sim, monkeypatch, 12, nan_position)
    r = sim.run(tmp_path, progress=False)
    assert r.status == "unstable" and r.summary["n_out"] == 0
    assert r.summary["message"].startswith("step 12 (t = ")
    assert "fluid particle 7 at (nan, nan) m: NaN position" in r.summary["message"]
    assert len(r.probes["t"]) == 2 and np.isfinite(r.probes["front"]).all()  # t = 0 and the last row, finite


def test_checksums_catch_a_damaged_array_in_a_readable_zip(tmp_path):
    # the zip is intact (numpy reads it) but one array changed: only the stored CRC-32 can tell
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.01, "output.vtu": False,
                                                  "output.snapshots": False})
    f = checkpoint.checkpoint_files(tmp_path)[-1]
    with np.load(f, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    assert set(json.loads(str(arrays["meta"]))["crc"]) == set(arrays) - {"meta"}
    arrays["u"] = arrays["u"].copy()
    arrays["u"][3, 0] += 1e-9
    np.savez(f, **arrays)
    with pytest.raises(checkpoint.CheckpointError, match="checksum mismatch in u"):
        checkpoint.load(f)


def test_a_new_checkpoint_is_verified_before_older_ones_go(tmp_path, monkeypatch):
    save = checkpoint._savez
    calls = []

    def damaged_third(fh, arrays):  # the third checkpoint and later are written wrong (a bad disk)
        calls.append(1)
        if len(calls) >= 3:
            arrays = {**arrays, "x": arrays["x"] + 1.0}
        save(fh, arrays)

    monkeypatch.setattr(checkpoint, "_savez", damaged_third)
    r = emps.run("dambreak", out=tmp_path, overrides={**SMALL, "checkpoint.every_steps": 50, "output.vtu": False,
                                                      "output.snapshots": False})
    assert r.status == "failed" and "checkpoint" in r.summary["message"] and "read back" in r.summary["message"]
    # the two good ones are kept, the bad one is gone, and the run resumes from the newest good one
    assert [int(f.stem[5:]) for f in checkpoint.checkpoint_files(tmp_path)] == [50, 100]
    monkeypatch.setattr(checkpoint, "_savez", save)
    assert emps.resume(tmp_path).summary["resumed_at_steps"] == [100]


def test_a_damaged_newest_checkpoint_is_reported_and_set_aside(reference, tmp_path, capsys):
    emps.run("dambreak", out=tmp_path, overrides={**SMALL, "time.end": 0.05, "checkpoint.every_steps": 100})
    files = checkpoint.checkpoint_files(tmp_path)
    files[-1].write_bytes(files[-1].read_bytes()[:1000])  # damaged on disk
    capsys.readouterr()
    assert main(["run", "--resume", str(tmp_path), "--quiet", "--set", "time.end=0.1"]) == 0
    err = capsys.readouterr().err
    assert f"checkpoint {files[-1]} is damaged, skipped" in err and f"resuming from {files[-2].name}" in err
    assert f"{files[-1]} is damaged, skipped" in (tmp_path / "run.log").read_text()
    assert (tmp_path / "checkpoints" / f"damaged_{files[-1].name}").exists()  # never one of the last two
    kept = checkpoint.checkpoint_files(tmp_path)
    assert len(kept) == 2 and all(checkpoint.load(f) for f in kept) and files[-1] not in kept
    # and it is the run done in one go
    assert (tmp_path / "probes.csv").read_text() == (reference.out / "probes.csv").read_text()


def test_resume_without_a_checkpoint_starts_the_known_run_again(reference, tmp_path, capsys):
    killed_at(tmp_path, 30, 1000)  # killed at step 30, before its first checkpoint
    assert checkpoint.checkpoint_files(tmp_path) == []
    assert main(["run", "--resume", str(tmp_path), "--quiet", "--set", "time.max_steps=0"]) == 0
    assert "starting the run again from the beginning" in capsys.readouterr().err
    assert (tmp_path / "probes.csv").read_bytes() == (reference.out / "probes.csv").read_bytes()
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == reference.summary["steps"]


def test_resumed_run_sums_the_loop_time_of_its_segments(tmp_path):
    """No timing is compared (a shared machine): the resumed run's loop time is the first segment's
    (stored in its final checkpoint) plus its own, so it is at least the first's (the bug: a resume
    counted its last segment only, and its speed came out doubled), and its speed is its particle
    steps over that sum."""
    over = {"resolution.l0": 0.024, "time.end": 0.4, "output.vtu": False, "output.snapshots": False}
    one = emps.run("dambreak", out=tmp_path / "one", overrides=over)
    first = emps.run("dambreak", out=tmp_path / "two", overrides={**over, "time.end": 0.2})
    meta = checkpoint.read_meta(checkpoint.checkpoint_files(tmp_path / "two")[-1])
    assert 0 < meta["loop_s"] <= first.summary["wall_time_s"]  # the final checkpoint holds the loop time
    resumed = emps.resume(tmp_path / "two", overrides={"time.end": 0.4})
    s = resumed.summary
    assert s["steps"] == one.summary["steps"] > first.summary["steps"]
    assert s["wall_time_s"] > meta["loop_s"]
    n_part = s["n_fluid"] + s["n_wall"] + s["n_dummy"] - s["n_out"]
    assert s["particle_steps_per_s"] == pytest.approx(n_part * s["steps"] / s["wall_time_s"], rel=1e-12)
    # resuming a finished run runs no step: its loop time is the stored one, not ~0 (the bug's 193 M p-steps/s)
    stored = checkpoint.read_meta(checkpoint.checkpoint_files(tmp_path / "one")[-1])["loop_s"]
    again = emps.resume(tmp_path / "one")
    assert again.summary["steps"] == one.summary["steps"]
    assert again.summary["wall_time_s"] >= stored > 0


def _copy_with_older_case(src, run, older):
    """A copy of the run folder ``src`` in ``run`` whose checkpoints' resolved case is changed by
    ``older(parameters)`` in place (as an older emps wrote it); returns ``run``."""
    import shutil

    shutil.copytree(src, run)
    for f in checkpoint.checkpoint_files(run):
        with np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays["meta"]))
        older(meta["parameters"])
        arrays["meta"] = np.array(json.dumps(meta))
        with open(f, "wb") as fh:
            np.savez(fh, **arrays)
    return run


def test_a_checkpoint_of_an_older_emps_without_the_newer_keys_resumes(reference, tmp_path):
    """A checkpoint written before keys were added to the schema (here collision.model and
    output.animation, added in this version) resumes: the missing keys take their defaults, which
    do not change the run, instead of counting as changed keys (exit 2)."""
    def older(par):
        del par["collision"]["model"], par["output"]["animation"]

    run = _copy_with_older_case(reference.out, tmp_path / "run", older)
    r = emps.resume(run, overrides={"time.end": 0.12})
    assert r.status == "completed" and r.summary["resumed_at_steps"] == [reference.summary["steps"]]
    assert r.summary["t_end"] == pytest.approx(0.12)


def test_a_checkpoint_of_an_older_emps_with_every_models_keys_resumes(reference, tmp_path):
    """Older versions stored every model's keys in the resolved case, and the dynamic collision's
    range as ``collision.distance``: such a checkpoint resumes (the range under its new name, the
    keys its models did not read left out), and its run is the same."""
    def older(par):
        assert par["collision"]["model"] == "dynamic"
        c = par["collision"]
        par["collision"] = {"model": "dynamic", "distance": c["range"], "restitution": c["restitution"],
                            "background": c["background"], "background_min": c["background_min"]}
        par["density"] = {**par["density"], "diffusion": 0.1}
        par["surface"] = {**par["surface"], "asymmetry": 0.5}

    run = _copy_with_older_case(reference.out, tmp_path / "run", older)
    r = emps.resume(run, overrides={"time.end": 0.12})
    assert r.status == "completed" and r.summary["resumed_at_steps"] == [reference.summary["steps"]]
    assert r.summary["parameters"]["collision"]["range"] == 0.8
