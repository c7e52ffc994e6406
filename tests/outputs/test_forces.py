"""Forces on wall parts (forces.csv, outputs/forces.py): the hydrostatic loads of a still tank, the
formula against a brute-force sum over all pairs, the file and its exact resume, bad input.

Hydrostatics: the built-in ``hydrostatic`` case (2D, 0.48 m wide, 36 rows of water at l0 = 0.012 m,
so h = 36 l0 = 0.432 m as laid) starts in equilibrium with the continuity density, P = rho g (top +
l0/2 - y); per metre of width the side wall carries rho g h^2 / 2 = 914.5 N, the floor rho g h L =
2032 N, and the side wall's moment about its bottom corner is rho g h^3 / 6 = 131.7 N m. The
discrete sums fall short of these by what the first fluid and wall layers at the free surface and
in the corners miss, an error of order l0 / h: 1.3 % for the side wall and 0.3 % for the floor here
(measured), inside the issue's 2 %; the moment is within 0.1 %. In 3D (a coarser 0.20 m cube of
water at l0 = 0.01 m, re = 2.1 l0) the faces x = 0, L are 1.6 % short and the faces y = 0, L 2.9 %:
the vertical edge columns behind two faces belong to the x faces (the tie rule), so the y faces
miss their share of the corner there; the bound per face is 2 % and 3.5 % for them, and the floor
carries the water's weight to rounding.
"""

import numpy as np
import pytest

import emps
from emps.case.schema import CaseError
from emps.cli import main
from emps.particles import FLUID, OUT, WALL
from emps.physics.kernel import weight_np
from emps.runtime import checkpoint
from emps.runtime.simulation import Simulation, read_probes

RHO, G = 1000.0, 9.8
QUIET = {"output.vtu": False, "output.snapshots": False, "output.animation": False, "checkpoint.every_seconds": 0}


def _rows(sim):
    """forces of the current state by part: {part: [Fx, Fy, (Fz,) M...]}."""
    v = np.array(sim.sample_forces()).reshape(len(sim.forces.parts), -1)
    return dict(zip(sim.forces.parts, v))


@pytest.fixture(scope="module")
def still():
    return Simulation(emps.load_case("hydrostatic", {"output.forces": True,
                                                     "output.moment_points": {"tank.right": [0.48, 0.0]}}))


def test_still_tank_2d_side_walls_floor_and_moment(still):
    l0 = still.l0
    h, L = 36 * l0, 0.48
    F = _rows(still)
    assert still.forces.parts == ["tank.bottom", "tank.left", "tank.right"]
    assert F["tank.right"][0] == pytest.approx(RHO * G * h * h / 2, rel=0.02)
    assert -F["tank.bottom"][1] == pytest.approx(RHO * G * h * L, rel=0.02)
    # left and right: equal and opposite (the tank is symmetric); neither carries a vertical load
    assert F["tank.left"][0] == pytest.approx(-F["tank.right"][0], rel=1e-12)
    assert abs(F["tank.right"][1]) < 0.005 * F["tank.right"][0]
    # the right wall's moment about its bottom corner (0.48, 0): clockwise, rho g h^3 / 6
    assert -F["tank.right"][2] == pytest.approx(RHO * G * h**3 / 6, rel=0.02)
    # the left wall's about the origin (the default point), the mirror image
    assert F["tank.left"][2] == pytest.approx(-F["tank.right"][2], rel=1e-9)


def _cube(l0=0.01, size=(0.2, 0.2), h=0.2, extra=None):
    data = {"case": {"name": "still3d", "dim": 3},
            "fluid": {"viscosity": 1e-3, "gravity": [0.0, 0.0, -G], "sound_speed": 20.0},
            "resolution": {"l0": l0},
            "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
            "pressure": {"model": "linear"}, "density": {"model": "continuity", "diffusion": 1.0},
            "surface": {"model": "none"},
            "geometry": {"tank": [*size, h + 4 * l0], "fluid": [{"min": [0.0] * 3, "max": [*size, h]}]},
            "output": {"forces": True, **(extra or {})}}
    return emps.load_case(data)


def test_still_tank_3d_per_face():
    sim = Simulation(_cube())
    Lx, Ly, h = 0.2, 0.2, 0.2
    F = _rows(sim)
    assert sim.forces.columns[:6] == [f"tank.bottom.{c}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    assert -F["tank.bottom"][2] == pytest.approx(RHO * G * h * Lx * Ly, rel=0.005)
    side = RHO * G * h * h / 2
    assert F["tank.right"][0] == pytest.approx(side * Ly, rel=0.02)
    assert F["tank.left"][0] == pytest.approx(-F["tank.right"][0], rel=1e-12)
    assert F["tank.back"][1] == pytest.approx(side * Lx, rel=0.035)
    assert F["tank.front"][1] == pytest.approx(-F["tank.back"][1], rel=1e-12)
    # the floor's moment about the origin: its weight acts at the centre (Lx/2, Ly/2)
    W = RHO * G * h * Lx * Ly
    assert F["tank.bottom"][3] == pytest.approx(-W * Ly / 2, rel=0.005)  # Mx = y Fz
    assert F["tank.bottom"][4] == pytest.approx(W * Lx / 2, rel=0.005)  # My = -x Fz


def _brute(sim):
    """The module's formula summed over all pairs with NumPy: {part: F [d]} (no moments); P_min
    over the fluid and wall particles within re_grad at the current positions."""
    p, prm = sim.particles, sim.params
    d = p.dim
    x, u, P, kind = p.x, p.u, p.pressure, p.kind
    fl = np.nonzero(kind == FLUID)[0]
    car = np.nonzero((kind == FLUID) | (kind == WALL))[0]
    pmin = np.zeros(len(P))
    for i in car:
        near = car[((x[car] - x[i]) ** 2).sum(axis=1) < prm.re_gradient**2]
        pmin[i] = min(P[i], P[near].min())
    out = {}
    for name in sim.forces.parts:
        k = sim.wall.part_names.index(name)
        js = p.n_fluid + np.nonzero(sim.wall.part == k)[0]
        assert (kind[js] == WALL).all()
        F = np.zeros(d)
        for j in js:
            dx = x[j] - x[fl]  # x_j - x_i
            r = np.sqrt((dx**2).sum(axis=1))
            m = prm.gradient.code
            f = {0: P[fl] + P[j], 1: P[j] - pmin[fl], 2: (P[fl] + P[j]) - (pmin[fl] + pmin[j])}[m]
            sel = r < prm.re_gradient
            wg = weight_np(1.0 / r[sel], prm.re_gradient)
            F += prm.l0**d * prm.gradient.coef * ((f[sel] * wg / r[sel] ** 2)[:, None] * dx[sel]).sum(axis=0)
            sel = r < prm.re_laplacian
            wl = weight_np(1.0 / r[sel], prm.re_laplacian)
            F += RHO * prm.l0**d * prm.viscosity * prm.laplacian.coef * (wl[:, None] * u[fl][sel]).sum(axis=0)
        out[name] = F
    return out


@pytest.mark.parametrize("model", ["sum", "min", "cmps"])
def test_formula_against_all_pairs(model):
    """A stirred state (jittered fluid, random pressures and velocities; some fluid out):
    the compiled gather over cells gives the brute-force sum over all pairs of the formula."""
    sim = Simulation(emps.load_case("hydrostatic", {"output.forces": ["tank.right", "tank.bottom"],
                                                    "resolution.l0": 0.024, "gradient.model": model,
                                                    "fluid.viscosity": 0.5}))
    p, rng = sim.particles, np.random.default_rng(1)
    nf, nw = p.n_fluid, p.n_fluid + p.n_wall
    p.x[:nf] += rng.uniform(-0.2, 0.2, (nf, 2)) * sim.l0
    p.u[:nf] = rng.normal(0, 0.3, (nf, 2))
    p.pressure[:nw] = rng.uniform(0, 3000, nw)
    p.kind[:5] = OUT  # no force
    sim.engine.clock["steps"] = 7  # (steps > 0: the wall pressures are the state's, not carried)
    got = _rows(sim)
    want = _brute(sim)
    for name, F in want.items():
        np.testing.assert_allclose(got[name][:2], F, rtol=1e-10, atol=1e-9 * np.abs(F).max())


def _short(folder, **extra):
    return emps.run("hydrostatic", out=folder, overrides={**QUIET, "output.forces": True, "time.end": 0.03,
                                                          "resolution.l0": 0.024, **extra})


def test_forces_csv_columns_rows_and_a_short_run(tmp_path):
    r = _short(tmp_path)
    text = (tmp_path / "forces.csv").read_text().splitlines()
    parts = ["tank.bottom", "tank.left", "tank.right"]
    assert text[0] == "t," + ",".join(f"{n}.{c}" for n in parts for c in ("Fx", "Fy", "Mz"))
    probes = read_probes(tmp_path)
    assert len(text) - 1 == len(probes["t"]) == len(r.forces["t"]) == 7
    assert np.array_equal(r.forces["t"], r.probes["t"])
    data = np.loadtxt(tmp_path / "forces.csv", delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_allclose(data[:, 0], probes["t"], rtol=1e-9)
    # still water after the short run: the loads stay within the 2D test's bounds (l0 = 0.024 m
    # here: 18 rows, h = 0.432 m; measured 2.5 % short on the wall at this coarser spacing)
    h = 18 * 0.024
    assert r.forces["tank.right.Fx"][-1] == pytest.approx(RHO * G * h * h / 2, rel=0.04)
    assert -r.forces["tank.bottom.Fy"][-1] == pytest.approx(RHO * G * h * 0.48, rel=0.02)
    # a fresh run without forces in the same folder: the old forces.csv goes with the old run
    r2 = emps.run("hydrostatic", out=tmp_path, overrides={**QUIET, "time.end": 0.005, "resolution.l0": 0.024})
    assert not (tmp_path / "forces.csv").exists() and r2.forces == {}


@pytest.mark.parametrize("model", ["sum", "cmps"])  # (cmps: P_min from the state, not the stepper's)
def test_forces_csv_survives_a_kill_and_resume_identically(tmp_path, model):
    ref = _short(tmp_path / "ref", **{"gradient.model": model})
    killed = _short(tmp_path / "k", **{"time.max_steps": 100, "checkpoint.every_steps": 40, "gradient.model": model})
    files = checkpoint.checkpoint_files(tmp_path / "k")
    assert int(files[-1].stem[5:]) == 100
    files[-1].unlink()  # killed at step 100: the folder holds rows after its last checkpoint (80)
    assert len(killed.forces["t"]) > len(checkpoint.load(files[-2]).arrays["force_rows"])
    resumed = emps.resume(tmp_path / "k", overrides={"time.max_steps": 0})
    assert resumed.summary["resumed_at_steps"] == [80]
    assert (tmp_path / "k" / "forces.csv").read_bytes() == (tmp_path / "ref" / "forces.csv").read_bytes()
    assert (tmp_path / "k" / "probes.csv").read_bytes() == (tmp_path / "ref" / "probes.csv").read_bytes()
    for k in ref.forces:
        assert np.array_equal(ref.forces[k], resumed.forces[k]), k


@pytest.mark.parametrize("overrides,key", [
    ({"output.forces": ["tank.rite"]}, "output.forces.0"),
    ({"output.forces": ["tank.left", "tank.left"]}, "output.forces.1"),
    ({"output.forces": []}, "output.forces"),
    ({"output.forces": "all"}, "output.forces"),
    ({"output.moment_point": [0.1, 0.2, 0.3]}, "output.moment_point"),
    ({"output.forces": True, "output.moment_points": {"tank.right": [0.48]}}, "output.moment_points.tank.right"),
    ({"output.forces": True, "output.moment_points": {"ramp": [0.48, 0.0]}}, "output.moment_points.ramp"),
    ({"output.forces": True, "wall.model": "one-layer", "density.model": "summation", "shifting.model": "none"},
     "output.forces"),
    ({"output.forces": True, "geometry.obstacles": [{"min": [0.1, 0.0], "max": [0.2, 0.1], "name": "tank.left"}]},
     "geometry.obstacles.0.name"),
    ({"output.forces": True, "geometry.obstacles": [{"min": [0.1, 0.0], "max": [0.2, 0.1], "name": "a,b"}]},
     "geometry.obstacles.0.name"),
])
def test_bad_force_keys_are_one_line_case_errors(overrides, key):
    with pytest.raises(CaseError) as e:
        emps.load_case("hydrostatic", overrides)
    msg = str(e.value)
    assert msg.startswith(f"key '{key}'") and "\n" not in msg


def test_cli_refuses_an_unknown_part_with_exit_2(tmp_path, capsys):
    assert main(["run", "hydrostatic", "--out", str(tmp_path / "x"), "--set", 'output.forces=["ramp"]']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "output.forces.0" in err[0] and "ramp" in err[0]


def test_obstacles_and_geometry_walls_are_parts():
    case = emps.load_case("hydrostatic", {
        "output.forces": True,
        "geometry.obstacles": [{"min": [0.1, 0.0], "max": [0.2, 0.1]}, {"min": [0.3, 0.0], "max": [0.4, 0.1],
                                                                        "name": "block"}],
        "geometry.walls": [{"name": "ramp", "kind": "slope", "toe": 0.42, "angle": 30.0}]})
    sim = Simulation(case)
    w = sim.wall
    assert w.part_names == ["tank.bottom", "tank.left", "tank.right", "obstacle.0", "block", "ramp"]
    assert len(w.part) == sim.particles.n_wall and set(np.unique(w.part)) == set(range(6))
    x = sim.particles.x[sim.particles.n_fluid: sim.particles.n_fluid + sim.particles.n_wall]
    ob = x[w.part == 3]
    assert (ob[:, 0] > 0.1).all() and (ob[:, 0] < 0.2).all()
    # the tank's faces: behind the plane of their face, corners to the nearest plane (ties: the floor)
    assert (x[w.part == 0][:, 1] < 0).all() and (x[w.part == 1][:, 0] < 0).all() and (x[w.part == 2][:, 0] > 0.48).all()
    F = _rows(sim)
    assert set(F) == set(w.part_names)


def test_a_full_disk_on_forces_csv_fails_cleanly_and_resumes_identically(tmp_path, monkeypatch):
    """The forces row that could not be written is due again with its probe row: the resumed run
    writes both once (runtime/loop.py), and both files end as the uninterrupted run's."""
    import errno
    import os

    from emps.outputs import files

    real, seen = files._write_all, [0]

    def write_all(fd, data):  # (as tests/runtime/test_diskfull.py: half written, then ENOSPC)
        if "forces.csv" in os.path.basename(os.readlink(f"/proc/self/fd/{fd}")):
            seen[0] += 1
            if seen[0] > 3:  # the header, the rows at t = 0 and 0.005 s
                os.write(fd, data[: len(data) // 2])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data)

    _short(tmp_path / "ref")
    monkeypatch.setattr(files, "_write_all", write_all)
    r = _short(tmp_path / "full")
    assert r.status == "failed" and "forces.csv" in r.summary["message"]
    assert len((tmp_path / "full" / "forces.csv").read_text().splitlines()) == 3
    assert len(r.probes["t"]) == len(r.forces["t"]) == 2
    monkeypatch.undo()
    resumed = emps.resume(tmp_path / "full")
    assert resumed.status == "completed"
    for name in ("forces.csv", "probes.csv"):
        assert (tmp_path / "full" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name


def test_a_box_on_the_floor_carries_the_water_above_it():
    """A box obstacle standing on the floor of the still tank (0.084 m wide, 0.096 m tall, 2D):
    its exposed faces are the top and the two sides, so the water pushes it down with the weight
    of the column above its top, rho g (h - 0.096) 0.084, sideways not at all (the sides cancel),
    and the moment about the origin is that weight at the box's centre line x = 0.222 m. The
    measured load is this to rounding (1e-12): away from the free surface and the tank's corners
    the sums are exact for the hydrostatic field."""
    sim = Simulation(emps.load_case("hydrostatic", {
        "output.forces": ["box"], "geometry.obstacles": [{"min": [0.18, 0.0], "max": [0.264, 0.096], "name": "box"}]}))
    Fx, Fy, Mz = sim.sample_forces()
    W = RHO * G * (36 * 0.012 - 0.096) * 0.084
    assert Fy == pytest.approx(-W, rel=1e-9)
    assert abs(Fx) < 1e-9 * W
    assert Mz == pytest.approx(-0.222 * W, rel=1e-9)
