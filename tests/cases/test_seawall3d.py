"""The ``seawall3d`` case (a dam-break bore on a sea wall from ``meshes/seawall.stl``): the shipped
mesh, the still water's hydrostatic load on it against closed forms and an independent line
integral over its profile, the validator fed with a made-up run, and a short coarse run's forces.csv."""

import math

import numpy as np
import pytest
import trimesh

import emps
from emps.case.schema import builtin_cases
from emps.geometry.shapes import source_shape
from emps.validation import VALIDATORS, validate_run
from emps.validation.rundata import RunData
from emps.validation.seawall import PART, SeaWall, still_level, still_water_load

MESH = builtin_cases()["seawall3d"].parent / "meshes" / "seawall.stl"
RHO, G = 1000.0, 9.81
COLS = ["t"] + [f"{PART}.{c}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]


def _placed(case):
    entry = next(w for w in case.geometry.walls if w.name == PART)
    return source_shape(entry, 3, case.geometry.tank, "solid").pieces[0]


def test_shipped_mesh_is_the_profile_extruded():
    """Watertight, outward, the unit-height profile of benchmarks/make_meshes.py over a unit width:
    the 45-degree face from the toe to (0.6, 0.6), the arc of radius 0.4 about (0.2, 0.6) to the nose
    at 60 degrees, the crest z = 1 and the landward face x = 1 (float32 vertices: 1e-7)."""
    m = trimesh.load(MESH, force="mesh")
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0 and len(m.faces) == 48
    assert np.allclose(m.bounds, [[0, 0, 0], [1, 1, 1]], atol=1e-7)
    v = m.vertices
    assert set(np.round(v[:, 1], 6)) == {0.0, 1.0}
    x, z = v[:, 0], v[:, 2]
    on_slope = np.abs(x - z) < 1e-7
    on_arc = np.abs(np.hypot(x - 0.2, z - 0.6) - 0.4) < 1e-6
    assert np.all(on_slope | on_arc | (np.abs(x - 1) < 1e-7) | (np.abs(z - 1) < 1e-7) | (np.abs(z) < 1e-7))
    nose = v[on_arc & (z > 0.94)]  # the arc's top, at 60 degrees
    assert np.allclose(nose[:, [0, 2]], [0.4, 0.6 + 0.4 * math.sin(math.radians(60))], atol=1e-6)


def test_still_water_load_against_closed_forms():
    """d0 = 0.09 m on the 45-degree face (toe x = 1.02 m, width 0.3 m, heel x = 1.26 m): the push
    rho g d0^2 W / 2, the weight of the water over the face -rho g d0^2 W / 2, and about the heel
    My = rho g W (d0^3 / 3 - (1.26 - 1.02) d0^2 / 2): p (2z - 0.24) along the face."""
    case = emps.load_case("seawall3d")
    tri = _placed(case)
    d0 = still_level(case)
    assert d0 == pytest.approx(0.09, abs=1e-12)
    F, Mo = still_water_load(tri, d0, RHO, G, [1.26, 0.15, 0.0])
    W = 0.3
    rel = 1e-6  # the file's float32 vertices, scaled
    assert F[0] == pytest.approx(RHO * G * d0**2 * W / 2, rel=rel)
    assert F[2] == pytest.approx(-RHO * G * d0**2 * W / 2, rel=rel)
    assert abs(F[1]) < 1e-9 * F[0] and abs(Mo[0]) < 1e-9 * F[0] and abs(Mo[2]) < 1e-9 * F[0]
    assert Mo[1] == pytest.approx(RHO * G * W * (d0**3 / 3 - 0.24 * d0**2 / 2), rel=rel)
    assert SeaWall().theory(case)["F"] == pytest.approx(F)


@pytest.mark.parametrize("level", [0.05, 0.144, 0.2, 0.226])
def test_still_water_load_against_the_profile_line_integral(level):
    """Up the face to the level, also on the wave-return arc (0.144-0.227 m, which faces down):
    per width, Fx = rho g level^2 / 2 (the projection) and Fz = -rho g \\int (level - z) dx along the
    profile from the toe (the polyline's segments, exact for a linear integrand): the triangles'
    clipping, normals and the end caps (left out: they face y) against a 2D sum of their own."""
    case = emps.load_case("seawall3d")
    F, _ = still_water_load(_placed(case), level, RHO, G, [0.0, 0.0, 0.0])
    m = trimesh.load(MESH, force="mesh")
    v = m.vertices[m.vertices[:, 1] < 0.5][:, [0, 2]].astype(np.float64) * 0.24 + [1.02, 0.0]
    up = v[(v[:, 0] < 1.26 - 1e-9) & (v[:, 1] < 0.24 - 1e-9) & ((v[:, 1] > 1e-9) | (v[:, 0] < 1.03))]
    up = up[np.argsort(up[:, 1])]  # the seaward face from the toe up: z increases along it
    fz = 0.0
    for a, b in zip(up[:-1], up[1:]):
        if a[1] >= level:
            break
        if b[1] > level:
            b = a + (level - a[1]) / (b[1] - a[1]) * (b - a)
        fz -= (b[0] - a[0]) * (level - 0.5 * (a[1] + b[1]))
    W = 0.3
    assert F[0] == pytest.approx(RHO * G * level**2 * W / 2, rel=1e-6)
    assert F[2] == pytest.approx(RHO * G * W * fz, rel=1e-6)


def _made_up_run(still_factor=1.0, t_end=1.2, dt=0.002):
    """A run whose still water loads the wall at ``still_factor`` x the theory until the bore
    reaches gauge H3 at 0.3 s, then a surge peaking at 0.5 s."""
    case = emps.load_case("seawall3d")
    th = SeaWall().theory(case)
    t = np.arange(0.0, t_end + dt / 2, dt)
    bump = np.exp(-(((t - 0.5) / 0.03) ** 2))
    H3 = np.where(t < 0.3, th["d0"], th["d0"] + 0.5 * (t - 0.3))
    probes = {"t": t, "H3": H3}
    F, Mo = th["F"], th["M"]
    forces = {"t": t}
    for k, c in enumerate(("Fx", "Fy", "Fz")):
        forces[f"{PART}.{c}"] = F[k] * (still_factor + 20.0 * bump)
    for k, c in enumerate(("Mx", "My", "Mz")):
        forces[f"{PART}.{c}"] = Mo[k] * still_factor - (10.0 * bump if c == "My" else 0.0)
    return RunData(run_dir=None, case=case, summary={"status": "completed"}, probes=probes, forces=forces), th


def test_validator_on_a_made_up_run():
    v = VALIDATORS["seawall3d"]
    rd, th = _made_up_run()
    m = v.metrics(rd)
    assert m["still_window_end"]["value"] == pytest.approx(0.3 + 0.5 * 0.015 / 0.5, abs=1e-9)
    for name in ("Fx_still_mean", "Fz_still_mean", "My_still_mean"):
        assert m[name]["error"] == pytest.approx(0.0, abs=1e-12), name
    assert m["Fx_still_mean"]["pass"]
    assert m["Fx_peak"]["value"] == pytest.approx(21.0 * th["F"][0])
    assert m["Fx_peak_time"]["value"] == pytest.approx(0.5)
    assert m["Fx_peak_10ms"]["value"] < m["Fx_peak"]["value"]
    # the impulse over 0.2 s from where Fx reaches twice the still load: the bump's integral nearly whole
    assert m["Fx_impulse"]["value"] == pytest.approx(th["F"][0] * (0.2 + 20 * 0.03 * math.sqrt(math.pi)), rel=0.01)
    assert m["Fy_symmetry"]["value"] == 0.0
    assert "pass" not in m["Fz_still_mean"] and "end_level" not in m  # Fz: information only; 1.2 s: no end figures
    # a still load 20 % short fails the bound
    m = v.metrics(_made_up_run(still_factor=0.8)[0])
    assert m["Fx_still_mean"]["pass"] is False and m["Fx_still_mean"]["error"] == pytest.approx(-0.2)


def test_validator_end_of_a_long_run_against_the_settled_water():
    """A 4 s run whose water ends at rest (from 1.9 s on) 0.16 m deep (above the face's 45-degree part, on the
    arc) in front of the wall: gauges H1-H3 (in front of the toe) read it, H4 (behind) reads 0, and
    the wall carries its hydrostatic load: zero errors, zero spread."""
    rd, th = _made_up_run(t_end=4.0)
    t = rd.probes["t"]
    late = t > 1.9  # (the end window: the last 2 s)
    h = 0.16
    for name in ("H1", "H2", "H3"):
        rd.probes[name] = np.where(late, h, rd.probes.get(name, np.full(len(t), th["d0"])))
    rd.probes["H4"] = np.zeros(len(t))
    F, _ = still_water_load(th["tri"], h, RHO, G, th["point"])
    assert F[0] == pytest.approx(RHO * G * h * h * 0.3 / 2, rel=1e-6)
    for k, c in ((0, "Fx"), (2, "Fz")):
        rd.forces[f"{PART}.{c}"] = np.where(late, F[k], rd.forces[f"{PART}.{c}"])
    m = VALIDATORS["seawall3d"].metrics(rd)
    assert m["end_level"]["value"] == pytest.approx(h) and m["end_level_spread"]["value"] == 0.0
    assert m["end_level_std"]["value"] == pytest.approx(0.0, abs=1e-15)
    assert m["Fx_end_mean"]["error"] == pytest.approx(0.0, abs=1e-12)
    assert m["Fz_end_mean"]["error"] == pytest.approx(0.0, abs=1e-12)


def test_a_short_coarse_run_writes_the_walls_forces(tmp_path):
    """l0 = 0.03 m (2 030 fluid, 6 074 wall particles), 0.02 s: forces.csv holds the sea wall's six
    columns, a row per probes.csv row, all finite; the validator reads it back (the still-water
    window has not ended yet: its figures are null, not an error)."""
    res = emps.run("seawall3d", out=tmp_path, overrides={
        "resolution.l0": 0.03, "time.end": 0.02, "output.vtu": False, "output.snapshots": False,
        "output.animation": False, "checkpoint.every_seconds": 0})
    assert res.status == "completed"
    head = (tmp_path / "forces.csv").read_text().splitlines()[0]
    assert head.split(",") == COLS
    assert len(res.forces["t"]) == len(res.probes["t"]) == 11
    assert all(np.isfinite(res.forces[c]).all() for c in COLS)
    assert res.forces[f"{PART}.Fx"][-1] > 0  # the still water pushes the wall landward
    rd = RunData.load(tmp_path)
    assert set(rd.forces) == set(COLS)
    out = validate_run(rd, VALIDATORS["seawall3d"], tmp_path / "v", report=False)
    assert out.metrics["Fx_still_mean"]["value"] is None and out.metrics["Fx_still_mean"]["pass"] is False
