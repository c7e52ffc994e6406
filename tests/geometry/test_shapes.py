"""Shapes and fluid from geometry (geometry/primitives.py, shapes.py, fluid.py): winding numbers
and distances on known shapes against their exact values, flood fills against box fills, the
inside of a polygon or mesh, and every kind of bad geometry refused with one line naming its key."""

import numpy as np
import pytest
import trimesh

from emps import Simulation, load_case
from emps.case.schema import CaseError, builtin_cases
from emps.cli import main
from emps.geometry.fluid import fluid_particles
from emps.geometry.primitives import nearest, triangle_normals, winding_number

MESHES = builtin_cases()["dambreak"].parent / "meshes"


def _square_segments(lo, hi, clockwise=False):
    p = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], dtype=float)
    if clockwise:
        p = p[::-1]
    return np.ascontiguousarray(p), np.ascontiguousarray(np.roll(p, -1, 0))


def test_winding_number_and_distance_of_a_square_and_an_l_shape():
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.5, 1.5, (400, 2))
    a, b = _square_segments(0.0, 1.0)
    inside = np.all((x > 0) & (x < 1), axis=1)
    w = winding_number(x, (a, b))
    assert np.allclose(w, inside.astype(float), atol=1e-12)  # counter-clockwise: +1 inside
    assert np.allclose(winding_number(x, _square_segments(0.0, 1.0, True)), -inside.astype(float), atol=1e-12)
    # exact distance to the square's boundary; the left normals of a counter-clockwise square point in
    out = np.sqrt((np.maximum(0, np.maximum(-x, x - 1)) ** 2).sum(1))
    exact = np.where(inside, np.minimum(x, 1 - x).min(1), out)
    dist, side = nearest(x, (a, b))
    assert np.allclose(dist, exact, rtol=0, atol=1e-14)
    assert np.array_equal(side, np.where(inside, 1.0, -1.0))
    # an L: the unit square less its upper right quarter
    p = np.array([[0, 0], [1, 0], [1, 0.5], [0.5, 0.5], [0.5, 1], [0, 1]], dtype=float)
    wl = winding_number(x, (p, np.roll(p, -1, 0)))
    in_l = inside & ~np.all(x > 0.5, axis=1)
    assert np.allclose(wl, in_l.astype(float), atol=1e-12)


def test_winding_number_and_distance_of_the_shipped_box_mesh():
    m = trimesh.load(MESHES / "box_obstacle.stl", force="mesh")
    tri = np.ascontiguousarray(m.vertices[m.faces])
    assert len(tri) == 12 and np.allclose(triangle_normals(tri).sum(0), 0)
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.5, 1.5, (500, 3))
    inside = np.all((x > 0) & (x < 1), axis=1)
    assert np.allclose(winding_number(x, (tri,)), inside.astype(float), atol=1e-12)
    out = np.sqrt((np.maximum(0, np.maximum(-x, x - 1)) ** 2).sum(1))
    exact = np.where(inside, np.minimum(x, 1 - x).min(1), out)
    dist, side = nearest(x, (tri,))
    assert np.allclose(dist, exact, rtol=0, atol=1e-14)
    assert np.array_equal(side, np.where(inside, -1.0, 1.0))  # outward normals: the outside is their side


def _case(dim=2, fluid=None, walls=(), tank=None, **over):
    tank = tank or ([0.6, 0.4] if dim == 2 else [0.3, 0.2, 0.2])
    fluid = fluid or [{"min": [0.0] * dim, "max": tank[:-1] + [0.1]}]
    return load_case({"case": {"dim": dim}, "resolution": {"l0": 0.02},
                      "fluid": {"gravity": [0.0] * (dim - 1) + [-9.8]},
                      "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
                      "geometry": {"tank": tank, "fluid": fluid, "walls": list(walls)},
                      "output": {"vtu": False, "snapshots": False, "animation": False}}, over)


@pytest.mark.parametrize("dim", [2, 3])
def test_flood_fill_of_an_open_tank_is_the_box_fill(dim):
    tank = [0.6, 0.4] if dim == 2 else [0.3, 0.2, 0.2]
    box = fluid_particles(_case(dim, [{"min": [0.0] * dim, "max": tank[:-1] + [0.13]}]))
    flood = fluid_particles(_case(dim, [{"kind": "flood", "seed": [0.05] * dim, "level": 0.13}]))
    assert np.array_equal(box, flood)


def test_flood_fill_stops_at_walls():
    """A solid polygon (a dyke) across the tank's floor, up to 0.2 m: water flooded from the left
    fills the left basin only, to the level; the right basin stays dry; the dyke displaces what it
    holds and l0/2 around it."""
    dyke = {"name": "dyke", "kind": "solid", "points": [[0.28, 0.0], [0.32, 0.0], [0.32, 0.2], [0.28, 0.2]]}
    x = fluid_particles(_case(2, [{"kind": "flood", "seed": [0.1, 0.05], "level": 0.14}], [dyke]))
    assert x[:, 0].max() < 0.28 and np.isclose(x[:, 0].max(), 0.27) and np.isclose(x[:, 1].max(), 0.13)
    assert len(x) == 14 * 7  # the 14 columns left of the dyke (x < 0.28), 7 rows below 0.14
    # the same level flooded from above the dyke spills over both basins
    x2 = fluid_particles(_case(2, [{"kind": "flood", "seed": [0.1, 0.05], "level": 0.3}], [dyke]))
    assert x2[:, 0].max() > 0.32 and len(x2) == 30 * 15 - 2 * 10  # less the dyke's 2 x 10 lattice points
    with pytest.raises(CaseError, match=r"key 'geometry.fluid.0.seed': .*lies in a wall"):
        Simulation(_case(2, [{"kind": "flood", "seed": [0.3, 0.05], "level": 0.15}], [dyke]))


def test_fluid_inside_a_polygon_and_a_mesh_is_the_box_fill():
    square = {"kind": "inside", "points": [[0.1, 0.04], [0.3, 0.04], [0.3, 0.12], [0.1, 0.12]]}
    assert np.array_equal(fluid_particles(_case(2, [square])),
                          fluid_particles(_case(2, [{"min": [0.1, 0.04], "max": [0.3, 0.12]}])))
    cube = {"kind": "inside", "file": str(MESHES / "box_obstacle.stl"), "scale": [0.1, 0.08, 0.06],
            "translation": [0.1, 0.04, 0.0]}
    assert np.array_equal(fluid_particles(_case(3, [cube])),
                          fluid_particles(_case(3, [{"min": [0.1, 0.04, 0.0], "max": [0.2, 0.12, 0.06]}])))


def test_mesh_solid_displaces_fluid_within_half_a_spacing():
    ramp = {"name": "ramp", "kind": "solid", "file": str(MESHES / "ramp.stl"), "scale": [0.15, 0.2, 0.1],
            "translation": [0.1, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0]}
    sim = Simulation(_case(3, walls=[ramp]))
    p = sim.particles
    xf = p.x[: p.n_fluid]
    from emps.geometry.layers import wall_shapes

    shape = wall_shapes(sim.case)[0]
    dist, _ = shape.distance(xf, np.inf)
    assert not shape.inside(xf).any() and dist.min() >= 0.01 * (1 - 1e-6)
    xw = p.x[p.n_fluid: p.n_total]
    assert shape.inside(xw).sum() > 50  # the ramp's own layers


def _err(tmp_path, walls=(), fluid=None, dim=3, **over):
    with pytest.raises(CaseError) as e:
        _case(dim, fluid, walls, **over)
    return str(e.value)


def test_bad_geometry_is_one_line_naming_the_key(tmp_path):
    box = str(MESHES / "box_obstacle.stl")
    plate = str(MESHES / "open_plate.stl")
    m = trimesh.load(box, force="mesh")
    inverted = tmp_path / "inverted.stl"
    trimesh.Trimesh(m.vertices, m.faces[:, ::-1], process=False).export(inverted)
    mixed = tmp_path / "mixed.stl"
    f = m.faces.copy()
    f[0] = f[0, ::-1]
    trimesh.Trimesh(m.vertices, f, process=False).export(mixed)
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not a mesh")
    small = {"scale": 0.05, "translation": [0.1, 0.05, 0.0]}
    cases = [
        ({"name": "a", "kind": "solid", "file": str(tmp_path / "none.stl")}, "geometry.walls.0", "does not exist"),
        ({"name": "a", "kind": "solid", "file": str(garbage)}, "geometry.walls.0", "no triangles|cannot be read"),
        ({"name": "a", "kind": "solid", "file": plate, **small}, "geometry.walls.0", "not watertight"),
        ({"name": "a", "kind": "solid", "file": str(inverted), **small}, "geometry.walls.0", "point inward"),
        ({"name": "a", "kind": "solid", "file": str(mixed), **small}, "geometry.walls.0", "inconsistent"),
        ({"name": "a", "kind": "surface", "file": str(mixed), "fluid_side": "normals", **small}, "geometry.walls.0",
         "inconsistent"),
        ({"name": "a", "kind": "solid", "file": box, "scale": 0.5}, "geometry.walls.0", "outside the tank"),
        ({"name": "a", "kind": "surface", "file": plate, **small}, "geometry.walls.0", "needs fluid_side"),
        ({"name": "a", "kind": "surface", "file": plate, "fluid_side": [0.11, 0.06, 0.0], **small},
         "geometry.walls.0", "lies on the surface"),
        ({"name": "a", "kind": "solid", "file": box, "rotation": 30.0, **small}, "geometry.walls.0.rotation",
         "three angles"),
        ({"name": "a", "kind": "solid", "file": box, "scale": [1, 2]}, "geometry.walls.0.scale", "3 components"),
        ({"name": "a", "kind": "solid", "file": box, "toe": 0.1}, "geometry.walls.0.toe", "does not take toe"),
        ({"name": "a", "kind": "slope", "toe": 0.1}, "geometry.walls.0", "toe and angle"),
        ({"name": "a", "kind": "slope", "toe": 0.1, "angle": 95}, "geometry.walls.0.angle", "less than 90"),
        ({"name": "a", "kind": "slope", "toe": 5.0, "angle": 10}, "geometry.walls.0", "below the tank's floor"),
        ({"name": "a", "kind": "solid", "file": 3}, "geometry.walls.0.file", "must be a string"),
    ]
    for wall, key, msg in cases:
        text = _err(tmp_path, [wall])
        assert text.startswith(f"key '{key}': ") and "\n" not in text, (text, key)
        assert __import__("re").search(msg, text), (text, msg)
    two = [{"name": "a", "kind": "slope", "toe": 0.1, "angle": 10}] * 2
    assert _err(tmp_path, two).startswith("key 'geometry.walls.1.name': duplicate")
    one = _err(tmp_path, [{"name": "a", "kind": "slope", "toe": 0.1, "angle": 10}], **{"wall.model": "one-layer"})
    assert one.startswith("key 'geometry.walls': ") and "particles" in one


def test_bad_polylines_are_refused(tmp_path):
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("x,z\n0,0\n0.1,abc\n")
    for points, msg in (([[0.1, 0.1]], "at least 2 points"),
                        ([[0.1, 0.1], [0.1, 0.1], [0.2, 0.2]], "coincide"),
                        ([[0.1, 0.1], [0.3, 0.3], [0.3, 0.1], [0.1, 0.3]], "crosses"),
                        ([[0.1, 0.1], [0.3, 0.1], [0.2, 0.1]], "folds back"),
                        ([[0.1, 0.1], [0.9, 0.1]], "outside the tank")):
        text = _err(tmp_path, [{"name": "l", "kind": "surface", "points": points, "fluid_side": [0.05, 0.35]}], dim=2)
        assert text.startswith("key 'geometry.walls.0': ") and msg in text, text
    text = _err(tmp_path, [{"name": "l", "kind": "surface", "file": str(bad_csv), "fluid_side": "normals"}], dim=2)
    assert "line 3" in text and "bad.csv" in text
    text = _err(tmp_path, [{"name": "p", "kind": "solid", "points": [[0.1, 0.1], [0.2, 0.1], [0.3, 0.1]]}], dim=2)
    assert "folds back" in text or "no area" in text
    text = _err(tmp_path, [{"name": "p", "kind": "solid", "points": [[0.1, 0.1, 0], [0.2, 0.1, 0], [0.3, 0.2, 0]]}],
                dim=2)
    assert text.startswith("key 'geometry.walls.0.points': ")


def test_mesh_paths_are_relative_to_the_case_file_and_errors_exit_2(tmp_path, capsys):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "cube.stl").write_bytes((MESHES / "box_obstacle.stl").read_bytes())
    text = (builtin_cases()["dambreak3d"]).read_text().replace(
        "[[geometry.obstacles]]\nmin = [0.66, 0.30, 0.0]\nmax = [0.82, 0.70, 0.16]",
        '[[geometry.walls]]\nname = "box"\nkind = "solid"\nfile = "m/cube.stl"\nscale = [0.16, 0.40, 0.16]\n'
        "translation = [0.66, 0.30, 0.0]")
    case_file = tmp_path / "db.toml"
    case_file.write_text(text)
    c = load_case(case_file)
    assert c.geometry.walls[0].file == str(tmp_path / "m" / "cube.stl") and not c.geometry.obstacles
    (tmp_path / "m" / "cube.stl").unlink()
    assert main(["run", str(case_file), "--quiet", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "geometry.walls.0" in err and "does not exist" in err
