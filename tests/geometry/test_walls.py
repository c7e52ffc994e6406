"""Walls from geometry (``geometry.walls``: meshes, polylines, slopes; geometry/layers.py): the box
obstacle of ``dambreak3d`` given as an STL file gives exactly the box's particles and byte-identical
probes; the layering of open surfaces (mesh and polyline) against the exact rows; slopes at six
angles have no hole in the wall's number density and hold a sliding block of water; the
placement against scipy's rotations."""

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from emps import Simulation, load_case
from emps.cli import main
from emps.geometry.slope import slope_plane
from emps.geometry.transform import place
from emps.particles import DUMMY, FLUID, WALL
from emps.walls.multilayer import ParticleWall

MARIN_BOX = {"name": "box", "kind": "solid", "file": "meshes/box_obstacle.stl",  # (relative to the built-in case)
             "scale": [0.16, 0.40, 0.16], "translation": [0.66, 0.30, 0.0]}


def test_dambreak3d_box_as_stl_lays_exactly_the_box_obstacle():
    box = Simulation(load_case("dambreak3d"))
    stl = Simulation(load_case("dambreak3d", {"geometry.obstacles": [], "geometry.walls": [MARIN_BOX]}))
    a, b = box.particles, stl.particles
    assert (a.n_fluid, a.n_wall, a.n_total) == (b.n_fluid, b.n_wall, b.n_total)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.kind, b.kind)  # positions, kinds and their order


def test_dambreak3d_box_as_stl_gives_byte_identical_probes(tmp_path):
    quiet = ["--quiet", "--set", "time.end=0.05", "--set", "output.vtu=false", "--set", "output.snapshots=false",
             "--set", "output.animation=false"]
    assert main(["run", "dambreak3d", "--out", str(tmp_path / "box"), *quiet]) == 0
    wall = ('geometry.walls=[{name="box", kind="solid", file="meshes/box_obstacle.stl", scale=[0.16, 0.40, 0.16], '
            'translation=[0.66, 0.30, 0.0]}]')
    assert main(["run", "dambreak3d", "--out", str(tmp_path / "stl"), *quiet, "--set", "geometry.obstacles=[]",
                 "--set", wall]) == 0
    box, stl = (tmp_path / "box" / "probes.csv").read_bytes(), (tmp_path / "stl" / "probes.csv").read_bytes()
    assert len(box.splitlines()) > 20 and box == stl


def _case2d(walls, fluid=None, tank=(1.0, 0.6), l0=0.02, re=2.1, **over):
    fluid = fluid or [{"min": [0.0, 0.5], "max": [0.1, 0.55]}]
    return load_case({"case": {"dim": 2}, "resolution": {"l0": l0}, "fluid": {"gravity": [0.0, -9.8]},
                      "kernel": {"radius_density": re, "radius_gradient": re, "radius_laplacian": re},
                      "geometry": {"tank": list(tank), "fluid": fluid, "walls": walls},
                      "output": {"vtu": False, "snapshots": False, "animation": False}}, over)


def _shape_particles(case):
    """(positions, kinds) of the wall and dummy particles the geometry.walls entries add (after the tank's)."""
    w = ParticleWall(case)
    xw, xd = w.build()
    case0 = case.model_copy(update={"geometry": case.geometry.model_copy(update={"walls": []})})
    nw, nd = (len(v) for v in ParticleWall(case0).build())
    return np.concatenate([xw[nw:], xd[nd:]]), np.r_[np.full(len(xw) - nw, WALL), np.full(len(xd) - nd, DUMMY)], w


def _key(x, l0):
    return set(map(tuple, np.round(x / l0 * 4).astype(int)))


@pytest.mark.parametrize("how", ["points", "csv"])
def test_polyline_surface_is_layered_behind_it(how, tmp_path):
    """A horizontal polyline across the 2D tank at z = 0.2 m (on the lattice), fluid above: its wall
    particles are the rows z = 0.2 - (j + 1/2) l0, WALL for j < wall_layers, DUMMY below, to
    total_layers, across the tank's width (the rows of a floor)."""
    pts = [[0.0, 0.2], [0.5, 0.2], [1.0, 0.2]]
    if how == "points":
        src = {"points": pts}
    else:
        f = tmp_path / "line.csv"
        f.write_text("# a floor\nx,z\n" + "\n".join(f"{x},{z}" for x, z in pts) + "\n")
        src = {"file": str(f)}
    case = _case2d([{"name": "floor", "kind": "surface", "fluid_side": [0.5, 0.4], **src}], re=3.5)
    x, kind, w = _shape_particles(case)
    assert (w.wall_layers, w.total_layers) == (3, 3)
    l0 = 0.02
    cols = (np.arange(50) + 0.5) * l0
    for j in range(w.total_layers):
        row = np.stack([cols, np.full(50, 0.2 - (j + 0.5) * l0)], 1)
        assert _key(row, l0) <= _key(x[kind == WALL], l0)
    assert len(x) == 50 * w.total_layers
    # "normals": the polyline walked left to right has the fluid on its left (above): the same
    case_n = _case2d([{"name": "floor", "kind": "surface", "fluid_side": "normals", **src}], re=3.5)
    assert np.array_equal(_shape_particles(case_n)[0], x)
    # a flood fill above it reaches down to l0/2 above it, and not below
    fl = Simulation(_case2d([{"name": "floor", "kind": "surface", "fluid_side": "normals", **src}], re=3.5,
                            fluid=[{"kind": "flood", "seed": [0.5, 0.3], "level": 0.4}])).particles
    xf = fl.x[: fl.n_fluid]
    assert np.isclose(xf[:, 1].min(), 0.21) and fl.n_fluid == 50 * 10


def test_open_mesh_surface_is_layered_behind_it():
    """The shipped open plate (two triangles) across a 3D tank at z = 0.1 m, fluid above: rows
    z = 0.1 - (j + 1/2) l0, WALL then DUMMY (radii 1.9, density 3.5: 1 wall + 2 dummy layers)."""
    from emps.case.schema import builtin_cases

    plate = str(builtin_cases()["dambreak"].parent / "meshes" / "open_plate.stl")
    case = load_case({"case": {"dim": 3}, "resolution": {"l0": 0.02}, "fluid": {"gravity": [0, 0, -9.8]},
                      "kernel": {"radius_density": 3.5, "radius_gradient": 1.9, "radius_laplacian": 1.9},
                      "geometry": {"tank": [0.2, 0.1, 0.3], "fluid": [{"min": [0, 0, 0.15], "max": [0.2, 0.1, 0.2]}],
                                   "walls": [{"name": "plate", "kind": "surface", "file": plate,
                                              "fluid_side": "normals", "scale": [0.2, 0.1, 1.0],
                                              "translation": [0.0, 0.0, 0.1]}]}})
    x, kind, w = _shape_particles(case)
    assert (w.wall_layers, w.total_layers) == (1, 3)
    l0 = 0.02
    g = np.stack(np.meshgrid((np.arange(10) + 0.5) * l0, (np.arange(5) + 0.5) * l0, indexing="ij"), -1).reshape(-1, 2)
    for j in range(3):
        row = np.c_[g, np.full(len(g), 0.1 - (j + 0.5) * l0)]
        assert _key(row, l0) <= _key(x[kind == (WALL if j == 0 else DUMMY)], l0)
    assert len(x) == 3 * len(g)


def _wall_density_on_plane(entry, re, l0=0.02, tank=(1.0, 0.6)):
    """Sum of w(r; re l0) over the particles of the wall at points l0/2 in front of its plane, every
    l0/16 along it, away from the tank's walls (their own particles left out of the comparison)."""
    case = _case2d([entry], tank=tank, l0=l0, re=re)
    x, _, _ = _shape_particles(case)
    n, p = slope_plane(case.geometry.walls[0], 2)
    t = np.array([n[1], -n[0]])
    s = np.arange(-2.0, 2.0, l0 / 16)
    pts = p + s[:, None] * t + 0.5 * l0 * n
    m = (re + 1) * l0
    pts = pts[(pts[:, 0] > m) & (pts[:, 0] < tank[0] - m) & (pts[:, 1] > m) & (pts[:, 1] < tank[1] - m)]
    tree, r_e = cKDTree(x), re * l0
    out = np.empty(len(pts))
    for a, xi in enumerate(pts):
        r = np.linalg.norm(x[tree.query_ball_point(xi, r_e)] - xi, axis=1)
        out[a] = (r_e / r[r < r_e] - 1).sum()
    return out


@pytest.mark.parametrize("re", [2.1, 3.5])
def test_slopes_have_no_holes_at_any_angle(re):
    """At 5-60 degrees, every point l0/2 in front of a slope sees at least the wall number density
    of a flat wall at its worst offset from the lattice (a horizontal plane at 0..l0 above a lattice
    line, the top layer l0/2..l0 below it): the Chebyshev layers leave no hole a particle could
    leak through. (The slope's plane passes through (0.1, 0.1) m, clear of the floor.)"""
    flat = min(_wall_density_on_plane({"name": "f", "kind": "slope", "points": [[0.0, 0.2 + dz], [1.0, 0.2 + dz]]},
                                      re).min() for dz in np.arange(0.0, 0.02, 0.02 / 8))
    assert flat > 0
    for angle in (5, 10, 20, 30, 45, 60):
        a = np.radians(angle)
        entry = {"name": "s", "kind": "slope", "points": [[0.1, 0.1], [0.1 + np.cos(a), 0.1 + np.sin(a)]]}
        got = _wall_density_on_plane(entry, re)
        assert len(got) > 30 and got.min() >= flat * (1 - 1e-12), (angle, got.min() / flat)


def test_slope_normals_and_shorthands():
    """The plane of a slope: its normal (-sin a, cos a) for a slope rising to +x, mirrored for -x,
    the same from two points; in 3D the same profile across the width."""
    for a in (5.0, 30.0, 60.0):
        r = np.radians(a)
        c = _case2d([{"name": "s", "kind": "slope", "toe": 0.3, "angle": a}])
        n, p = slope_plane(c.geometry.walls[0], 2)
        assert np.allclose(n, [-np.sin(r), np.cos(r)], rtol=0, atol=1e-15) and np.array_equal(p, [0.3, 0.0])
        c = _case2d([{"name": "s", "kind": "slope", "toe": 0.7, "angle": a, "rises": "-x"}])
        assert np.allclose(slope_plane(c.geometry.walls[0], 2)[0], [np.sin(r), np.cos(r)], atol=1e-15)
        c = _case2d([{"name": "s", "kind": "slope", "points": [[0.3, 0.0], [0.3 + np.cos(r), np.sin(r)]]}])
        assert np.allclose(slope_plane(c.geometry.walls[0], 2)[0], [-np.sin(r), np.cos(r)], atol=1e-15)
    case = load_case({"case": {"dim": 3}, "fluid": {"gravity": [0, 0, -9.8]},
                      "geometry": {"tank": [1.0, 0.2, 0.5], "fluid": [{"min": [0, 0, 0], "max": [0.2, 0.2, 0.2]}],
                                   "walls": [{"name": "s", "kind": "slope", "toe": 0.3, "angle": 30.0}]}})
    entry = case.geometry.walls[0]
    assert np.allclose(slope_plane(entry, 3)[0], [-0.5, 0.0, np.sqrt(3) / 2], atol=1e-15)


def test_3d_slope_is_the_2d_slope_across_the_width():
    """In 3D a slope's particles are the 2D slope's (x, z) nodes and kinds, in every y column of the
    tank: the side walls' layers lie outside the tank, so no node gets nearer a free node along y."""
    entry = {"name": "s", "kind": "slope", "toe": 0.1, "angle": 20.0}
    x2, k2, _ = _shape_particles(_case2d([entry], tank=(0.5, 0.3), fluid=[{"min": [0.0, 0.2], "max": [0.1, 0.25]}]))
    c3 = load_case({"case": {"dim": 3}, "resolution": {"l0": 0.02}, "fluid": {"gravity": [0.0, 0.0, -9.8]},
                    "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
                    "geometry": {"tank": [0.5, 0.1, 0.3], "fluid": [{"min": [0.0, 0.0, 0.2], "max": [0.1, 0.1, 0.25]}],
                                 "walls": [entry]}})
    x3, k3, _ = _shape_particles(c3)
    ys = (np.arange(5) + 0.5) * 0.02
    want = {(*_key(np.array([[x, y, z]]), 0.02), k) for (x, z), k in zip(x2, k2) for y in ys}
    got = {(*_key(np.array([p]), 0.02), k) for p, k in zip(x3, k3)}
    assert len(x3) == 5 * len(x2) and got == want


def test_water_on_a_30_degree_slope_never_crosses_it():
    """A block of water dropped onto a 30 degree slope lands and slides down it; over 1200 steps no
    fluid particle gets behind the slope's plane by more than l0/2 (the top wall layer lies 0..l0
    below the plane, l0/2 on average: a particle deeper would be among the wall particles; -0.007
    l0 measured) nor closer than l0/4 to a wall particle (half the collision distance; 0.58 l0
    measured), nor leaves the domain."""
    l0 = 0.01
    case = _case2d([{"name": "beach", "kind": "slope", "toe": 0.05, "angle": 30.0}], tank=(0.4, 0.3), l0=l0,
                   re=2.1, fluid=[{"min": [0.2, 0.13], "max": [0.26, 0.17]}], **{"time.end": 1.0})
    n, p = slope_plane(case.geometry.walls[0], 2)
    sim = Simulation(case)
    nf = sim.particles.n_fluid
    walls = cKDTree(sim.particles.x[sim.particles.kind == WALL])
    assert nf == 24 and ((sim.particles.x[:nf] - p) @ n).min() > 1.4 * l0  # dropped from above the slope
    x0 = sim.particles.x[:nf, 0].min()
    for _ in range(60):
        sim.advance_engine(np.inf, max_steps=20)
        sim.check()
        x = sim.particles.x[:nf]
        assert np.all(sim.particles.kind[:nf] == FLUID)
        assert ((x - p) @ n).min() > -0.5 * l0 and walls.query(x)[0].min() > 0.25 * l0
    assert sim.umax > 0.5 and x[:, 0].min() < x0 - 2 * l0  # it slides down


def test_placement_matches_scipy_rotations():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(20, 3))
    for angles in ([30.0, 0.0, 0.0], [0.0, 45.0, 0.0], [10.0, -20.0, 75.0]):
        want = Rotation.from_euler("xyz", angles, degrees=True).apply(x * [1.0, 2.0, 0.5]) + [1.0, 2.0, 3.0]
        assert np.allclose(place(x, [1.0, 2.0, 0.5], angles, [1.0, 2.0, 3.0]), want, rtol=0, atol=1e-14)
    y = rng.normal(size=(20, 2))
    want = Rotation.from_euler("z", 30.0, degrees=True).apply(np.c_[y, np.zeros(20)])[:, :2]
    assert np.allclose(place(y, 1.0, 30.0, None), want, rtol=0, atol=1e-14)
    assert np.array_equal(place(y, 0.3, None, [0.66, 0.3]), y * 0.3 + [0.66, 0.3])  # no rotation: exact
