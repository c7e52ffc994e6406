"""Write the small meshes shipped with emps (src/emps/cases/meshes/), from their definitions here.

- ``box_obstacle.stl``: the unit cube [0, 1]^3, 12 triangles, normals outward. Placed with
  ``scale = [0.16, 0.40, 0.16]`` and ``translation = [0.66, 0.30, 0.0]`` it is the MARIN box of
  ``dambreak3d`` (vertices 0 and 1 are exact in the file's float32, so the placed box is exactly
  ``[0.66, 0.82] x [0.30, 0.70] x [0, 0.16]``: tests/geometry/test_walls.py);
- ``ramp.stl``: a wedge (a ramp) of unit length, width and height, rising along +x: 8 triangles;
- ``open_plate.stl``: a unit square in the plane z = 0, normal +z, 2 triangles (an open surface);
- ``seawall.stl``: a sea wall with a wave-return (recurve) crest, ``seawall_profile()`` extruded
  over a unit width (y = 0..1), unit height: the seaward face rises at 45 degrees from the toe
  (0, 0) to (0.6, 0.6), curves back seaward on a circle of radius 0.4 (centre (0.2, 0.6)) to the
  nose (0.4, 0.6 + 0.4 sin 60 deg), the crest is z = 1 from x = 0.4 to 1, the landward face x = 1.
  ``seawall3d`` places it with ``scale = [0.24, 0.3, 0.24]`` (0.24 m high, the tank's width);
- ``seawall.csv``: the same profile as a closed 2D polyline (x, z; counter-clockwise), for a 2D
  case's ``kind = "solid"`` wall (README, "Worked example").

    python benchmarks/make_meshes.py
"""

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[1] / "src" / "emps" / "cases" / "meshes"


def box() -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    m.apply_translation([0.5, 0.5, 0.5])
    return m


def ramp() -> trimesh.Trimesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, 0, 1], [1, 1, 1]], dtype=float)
    f = np.array([[0, 2, 1], [0, 3, 2],  # floor (normal -z)
                  [1, 2, 5], [1, 5, 4],  # back wall x = 1 (normal +x)
                  [0, 1, 4], [3, 5, 2],  # the sides y = 0, y = 1
                  [0, 4, 5], [0, 5, 3]])  # the slope
    m = trimesh.Trimesh(v, f, process=True)
    trimesh.repair.fix_normals(m)
    return m


def plate() -> trimesh.Trimesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    return trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=True)


def seawall_profile(n_arc: int = 8) -> np.ndarray:
    """The sea wall's cross-section in the x-z plane, counter-clockwise, unit height (docstring above)."""
    toe, top_slope = [0.0, 0.0], [0.6, 0.6]
    th = np.radians(np.linspace(0.0, 60.0, n_arc + 1))[1:]
    arc = np.stack([0.2 + 0.4 * np.cos(th), 0.6 + 0.4 * np.sin(th)], axis=1)
    return np.array([[1.0, 0.0], [1.0, 1.0], [0.4, 1.0], *arc[::-1], top_slope, toe])


def _ear_clip(p: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (vertex indices, counter-clockwise) of a simple counter-clockwise polygon."""
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    idx, tris = list(range(len(p))), []
    while len(idx) > 3:
        for k in range(len(idx)):
            i, j, n = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if cross(p[i], p[j], p[n]) <= 0:  # a reflex (or flat) corner is no ear
                continue
            if any(cross(p[i], p[j], p[m]) >= 0 and cross(p[j], p[n], p[m]) >= 0 and cross(p[n], p[i], p[m]) >= 0
                   for m in idx if m not in (i, j, n)):
                continue
            tris.append((i, j, n))
            idx.pop(k)
            break
        else:
            raise ValueError("no ear found: the polygon is not simple")
    tris.append(tuple(idx))
    return tris


def seawall() -> trimesh.Trimesh:
    p = seawall_profile()
    n = len(p)
    # the profile's (x, z) at y = 0 (vertices 0..n-1) and y = 1 (n..2n-1)
    v = np.concatenate([np.stack([p[:, 0], np.zeros(n), p[:, 1]], 1), np.stack([p[:, 0], np.ones(n), p[:, 1]], 1)])
    caps = _ear_clip(p)
    faces = [(a, b, c) for a, b, c in caps] + [(a + n, c + n, b + n) for a, b, c in caps]
    for k in range(n):
        a, b = k, (k + 1) % n
        faces += [(a, b + n, b), (a, a + n, b + n)]
    m = trimesh.Trimesh(v, np.array(faces), process=True)
    trimesh.repair.fix_normals(m)
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert abs(m.volume - area) < 1e-12, (m.volume, area)  # the caps tile the profile: no overlap
    return m


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name, mesh in (("box_obstacle", box()), ("ramp", ramp()), ("open_plate", plate()), ("seawall", seawall())):
        assert mesh.is_winding_consistent and (name == "open_plate" or (mesh.is_watertight and mesh.volume > 0))
        mesh.export(OUT / f"{name}.stl")
        print(f"wrote {OUT / name}.stl: {len(mesh.faces)} triangles")
    rows = "".join(f"{float(x)!r},{float(z)!r}\n" for x, z in seawall_profile())
    (OUT / "seawall.csv").write_text("# the sea wall's profile, unit height (benchmarks/make_meshes.py)\nx,z\n" + rows)
    print(f"wrote {OUT / 'seawall.csv'}: {len(seawall_profile())} points")


if __name__ == "__main__":
    main()
