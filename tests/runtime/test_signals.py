"""Real signals to a running ``emps run``: SIGINT and SIGTERM end it cleanly (checkpoint, status
``interrupted``, exit 130 / 143), SIGKILL leaves every file readable; each run, resumed, ends
bit-identical to the same run done in one go."""

import json
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import emps
from emps.outputs.vtu import read_vtu_points
from emps.runtime import checkpoint

CASE = {"resolution.l0": 0.024, "time.end": 0.25, "output.snapshot_interval": 0.1}
SETS = [a for k, v in CASE.items() for a in ("--set", f"{k}={v}")]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return emps.run("dambreak", out=tmp_path_factory.mktemp("ref"), overrides=CASE)


def start_and_signal(out, sig):
    """Start a run, wait for its first checkpoint (the run is then well under way), send ``sig``."""
    proc = subprocess.Popen([sys.executable, "-m", "emps", "run", "dambreak", "--quiet", "--out", str(out), *SETS,
                             "--set", "checkpoint.every_steps=40"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not checkpoint.checkpoint_files(out):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.002)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def assert_outputs_readable(out):
    lines = (out / "probes.csv").read_text().splitlines()
    assert lines[0] == "t,front,p_B,p_C" and len(lines) > 2
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])  # every row whole
    assert rows.shape[1] == 4 and np.all(np.diff(rows[:, 0]) > 0)
    ET.parse(out / "particles.pvd")
    for f in (out / "vtu").glob("*.vtu"):
        pts, fields = read_vtu_points(f)
        assert len(pts) == len(fields["pressure"]) > 0
    for f in (out / "snapshots").glob("*.png"):
        b = f.read_bytes()
        assert b[:8] == b"\x89PNG\r\n\x1a\n" and b[-12:-4] == b"\x00\x00\x00\x00IEND"
    assert not [f for f in out.rglob(".*.tmp")]


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_signal_then_resume_is_bit_identical(reference, tmp_path, sig, code):
    rc, err = start_and_signal(tmp_path, sig)
    assert rc == code, err
    assert "Traceback" not in err
    if sig == signal.SIGKILL:
        assert_outputs_readable(tmp_path)
        s = json.loads((tmp_path / "summary.json").read_text())  # written before the first step
        assert s["status"] == "running" and s["parameters"]["checkpoint"]["every_steps"] == 40
        assert {k: v for k, v in s["parameters"].items() if k != "checkpoint"} == \
            {k: v for k, v in reference.summary["parameters"].items() if k != "checkpoint"}
        assert (tmp_path / "run.lock").exists()  # a dead pid's lock: the resume takes it over
    else:
        s = json.loads((tmp_path / "summary.json").read_text())
        assert s["status"] == "interrupted" and s["signal"] == sig.name
        assert s["steps"] < reference.summary["steps"]  # it stopped early...
        assert checkpoint.latest(tmp_path).steps == s["steps"]  # ...after checkpointing that step
        assert "emps run --resume" in err and len(err.strip().splitlines()) == 1
        assert_outputs_readable(tmp_path)
    resumed = emps.resume(tmp_path)
    assert resumed.status == "completed"
    assert (tmp_path / "probes.csv").read_text() == (reference.out / "probes.csv").read_text()
    for k in reference.probes:
        assert np.array_equal(reference.probes[k], resumed.probes[k])
    a, b = checkpoint.latest(reference.out), checkpoint.latest(tmp_path)
    for k in ("x", "u", "kind", "pressure", "number_density"):
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    assert resumed.summary["steps"] == reference.summary["steps"]


def test_sigkill_before_the_first_checkpoint_then_resume_starts_again_identically(reference, tmp_path):
    """Killed while its folder holds no checkpoint (the default policy writes the first after
    120 s): ``--resume`` starts the known run again and gives the run done in one go."""
    proc = subprocess.Popen([sys.executable, "-m", "emps", "run", "dambreak", "--quiet", "--out", str(tmp_path), *SETS],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    probes = tmp_path / "probes.csv"
    while not (probes.exists() and len(probes.read_text().splitlines()) > 3):  # under way
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert checkpoint.checkpoint_files(tmp_path) == []
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "running"
    r = subprocess.run([sys.executable, "-m", "emps", "run", "--resume", str(tmp_path), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "starting the run again from the beginning" in r.stderr
    assert probes.read_bytes() == (reference.out / "probes.csv").read_bytes()
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "completed"
