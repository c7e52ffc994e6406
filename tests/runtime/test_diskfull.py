"""A disk that fills: a failed write stops the run with a clear message and a resumable checkpoint,
and leaves no half-written file. The full disk is injected: the write of one file writes half its
bytes and then fails with ENOSPC, as a real full disk does."""

import errno
import os

import numpy as np
import pytest

import emps
from emps.outputs import files
from emps.runtime import checkpoint

SMALL = {"resolution.l0": 0.024, "time.end": 0.1, "output.snapshot_interval": 0.03}
ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return emps.run("dambreak", out=tmp_path_factory.mktemp("ref"), overrides=SMALL)


def fill_disk_on(monkeypatch, match, after=0):
    """Writes to files whose name contains ``match`` fail (half written, then ENOSPC), from the
    ``after``-th such write on."""
    real = files._write_all
    seen = {"n": 0}

    def write_all(fd, data):
        name = os.readlink(f"/proc/self/fd/{fd}")
        if match in os.path.basename(name):
            seen["n"] += 1
            if seen["n"] > after:
                os.write(fd, data[: len(data) // 2])
                raise ENOSPC
        real(fd, data)

    monkeypatch.setattr(files, "_write_all", write_all)
    return seen


def assert_nothing_half_written(out):
    assert not list(out.rglob(".*.tmp"))
    text = (out / "probes.csv").read_text()
    assert text.endswith("\n")
    assert all(len(ln.split(",")) == 4 for ln in text.splitlines())


def assert_resumes_to(reference, out):
    resumed = emps.resume(out)
    assert resumed.status == "completed"
    assert (out / "probes.csv").read_text() == (reference.out / "probes.csv").read_text()
    frames = [sorted(f.name for f in (o / "vtu").glob("*.vtu")) for o in (out, reference.out)]
    assert frames[0] == frames[1]
    assert (out / "particles.pvd").read_text() == (reference.out / "particles.pvd").read_text()
    a, b = checkpoint.latest(reference.out), checkpoint.latest(out)
    for k in ("x", "u", "kind", "pressure", "number_density"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k


def test_full_disk_on_a_vtu_file(reference, tmp_path, monkeypatch):
    fill_disk_on(monkeypatch, "particles_00001.vtu")  # the VTU at t = 0.05 s
    r = emps.run("dambreak", out=tmp_path, overrides=SMALL)
    assert r.status == "failed" and r.exit_code == 1
    assert "vtu/particles_00001.vtu" in r.summary["message"] and "No space left on device" in r.summary["message"]
    assert "emps run --resume" in r.summary["message"]
    assert r.summary["t_end"] == pytest.approx(0.05) and r.summary["t_end"] < 0.1  # it stopped there
    assert not (tmp_path / "vtu" / "particles_00001.vtu").exists()
    assert (tmp_path / "particles.pvd").read_text().count("<DataSet") == 1
    assert checkpoint.latest(tmp_path).steps == r.summary["steps"]  # checkpointed where it stopped
    assert_nothing_half_written(tmp_path)
    monkeypatch.undo()  # space freed: the resumed run writes the missing VTU from the same state
    assert_resumes_to(reference, tmp_path)


def test_full_disk_on_the_probe_file(reference, tmp_path, monkeypatch):
    fill_disk_on(monkeypatch, "probes.csv", after=7)
    r = emps.run("dambreak", out=tmp_path, overrides=SMALL)
    assert r.status == "failed" and "probes.csv" in r.summary["message"]
    lines = (tmp_path / "probes.csv").read_text().splitlines()
    assert len(lines) == 7  # the 7 writes that succeeded: the header and the rows at t = 0 ... 0.025 s
    assert r.summary["t_end"] == pytest.approx(0.03)  # the run stopped at the row it could not write
    assert_nothing_half_written(tmp_path)
    monkeypatch.undo()
    assert_resumes_to(reference, tmp_path)


def test_full_disk_on_a_checkpoint(reference, tmp_path, monkeypatch):
    real = checkpoint._savez

    def savez(f, arrays):
        if "step_0000000200" in f.name or "step_0000000446" in f.name:  # the disk fills after step 100
            f.write(b"PK\x03\x04 half a zip")
            raise ENOSPC
        real(f, arrays)

    monkeypatch.setattr(checkpoint, "_savez", savez)
    r = emps.run("dambreak", out=tmp_path, overrides={**SMALL, "checkpoint.every_steps": 100})
    assert r.status == "failed" and r.summary["steps"] == 200
    m = r.summary["message"]
    assert "writing a checkpoint failed: No space left on device" in m and "step 100" in m
    assert [int(f.stem[5:]) for f in checkpoint.checkpoint_files(tmp_path)] == [100]
    assert_nothing_half_written(tmp_path)
    monkeypatch.undo()
    assert_resumes_to(reference, tmp_path)


def test_atomic_write_leaves_old_content_or_nothing(tmp_path, monkeypatch):
    target = tmp_path / "a.txt"
    files.atomic_write(target, "old\n")
    fill_disk_on(monkeypatch, ".txt")
    with pytest.raises(OSError):
        files.atomic_write(target, "new content\n" * 1000)
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["a.txt"]
    with pytest.raises(OSError):
        files.atomic_write(tmp_path / "b.txt", "x" * 100)
    assert not (tmp_path / "b.txt").exists() and os.listdir(tmp_path) == ["a.txt"]


def test_csv_writer_cuts_back_a_half_row(tmp_path, monkeypatch):
    w = files.CsvWriter(tmp_path / "c.csv", ["a", "b"], rows=[[1.0, 2.0]])
    w.row([3.0, 4.0])
    fill_disk_on(monkeypatch, "c.csv")
    with pytest.raises(OSError):
        w.row([5.5, 6.5])
    monkeypatch.undo()
    assert (tmp_path / "c.csv").read_text() == "a,b\n1,2\n3,4\n"
    w.row([7.0, 8.0])  # space again: appending goes on from the last whole row
    w.close()
    assert (tmp_path / "c.csv").read_text() == "a,b\n1,2\n3,4\n7,8\n"
