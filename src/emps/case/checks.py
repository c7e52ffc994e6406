"""The checks across the sections of a case: dimensions, boxes inside the tank, the wall
model's requirements, the shapes of ``geometry.walls`` and ``geometry.fluid`` (read from their
files), probes, forces and motions. Each raises ``BadKey`` naming one key; ``Case`` runs them
after its sections are validated (``emps.case.sections``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # (the annotations name the sections of ``emps.case.sections``, which imports this module)
    from emps.case.sections import Box, Case, FluidBlock, Placed


class BadKey(ValueError):
    """A check's finding about one key: exit 2 with ``key '<key>': <msg>``."""

    def __init__(self, key: str, msg: str):
        super().__init__(msg)
        self.key = key
        self.msg = msg


def _source(shape: Placed, key: str, d: int) -> None:
    """Exactly one of file and points (points in 2D only), and the placement's components."""
    if (shape.file is None) == (shape.points is None):
        raise BadKey(key, "give either file or points" if d == 2 else "needs file (a triangle mesh)")
    if d == 3 and shape.points is not None:
        raise BadKey(f"{key}.points", "a 3D shape is a mesh file: use file")
    if shape.points is not None and any(len(p) != 2 for p in shape.points):
        raise BadKey(f"{key}.points", "each point needs 2 components [x, z]")
    if isinstance(shape.scale, list) and len(shape.scale) != d:
        raise BadKey(f"{key}.scale", f"needs one number or {d} components")
    if d == 2 and isinstance(shape.rotation, list):
        raise BadKey(f"{key}.rotation", "a 2D rotation is one angle (degrees about z)")
    if d == 3 and shape.rotation is not None and (not isinstance(shape.rotation, list) or len(shape.rotation) != 3):
        raise BadKey(f"{key}.rotation", "a 3D rotation is three angles [rx, ry, rz] (degrees)")
    if shape.translation is not None and len(shape.translation) != d:
        raise BadKey(f"{key}.translation", f"needs {d} components")


def _unused(shape: Placed, key: str, what: str, names) -> None:
    for n in names:
        if getattr(shape, n) is not None:
            raise BadKey(f"{key}.{n}", f"{what} does not take {n}")


def _check_block(case: Case, key: str, blk: Box | FluidBlock, what: str, thinnest: float, thin_msg: str) -> None:
    """A box (fluid block or obstacle): d components, min < max, inside the tank, not too thin."""
    d, tank = case.case.dim, case.geometry.tank
    if len(blk.min) != d or len(blk.max) != d:
        raise BadKey(key, f"min and max need {d} components")
    if any(lo >= hi for lo, hi in zip(blk.min, blk.max)):
        raise BadKey(key, "min must be below max in every direction")
    tol = 1e-9
    if any(lo < -tol or hi > t + tol for lo, hi, t in zip(blk.min, blk.max, tank)):
        raise BadKey(key, f"{what} {blk.min}..{blk.max} lies outside the tank {tank}")
    if any(hi - lo < thinnest * (1 - 1e-9) for lo, hi in zip(blk.min, blk.max)):
        raise BadKey(key, thin_msg)


def _check_walls(case: Case) -> None:
    """``geometry.walls``: names, keys per kind, and the shapes themselves (read and checked)."""
    from emps.geometry.layers import wall_shape

    d, names = case.case.dim, set()
    if case.geometry.walls and case.wall.model != "particles":
        raise BadKey("geometry.walls", "walls from meshes, polylines and slopes are laid as particle "
                     "layers: they need wall.model = \"particles\"")
    for k, w in enumerate(case.geometry.walls):
        key = f"geometry.walls.{k}"
        if w.name in names:
            raise BadKey(f"{key}.name", f"duplicate wall name {w.name!r}")
        names.add(w.name)
        if w.kind == "slope":
            _unused(w, key, "a slope", ("file", "scale", "rotation", "translation", "fluid_side"))
            if (w.points is None) == (w.angle is None or w.toe is None):
                raise BadKey(key, "a slope takes toe and angle, or two points [[x, z], [x, z]]")
            if w.points is not None and (len(w.points) != 2 or any(len(p) != 2 for p in w.points)):
                raise BadKey(f"{key}.points", "a slope's points are two [x, z] pairs")
            if w.points is not None:
                _unused(w, key, "a slope given by points", ("toe", "angle", "rises"))
        else:
            _unused(w, key, f"a {w.kind}", ("toe", "angle", "rises"))
            _source(w, key, d)
            if w.kind == "solid":
                _unused(w, key, "a solid", ("fluid_side",))
            elif w.fluid_side is None:
                raise BadKey(key, "a surface needs fluid_side: a point in the fluid, or \"normals\"")
            elif isinstance(w.fluid_side, list) and len(w.fluid_side) != d:
                raise BadKey(f"{key}.fluid_side", f"needs {d} components (a point in the fluid)")
        try:
            wall_shape(case, w)
        except ValueError as e:
            raise BadKey(key, str(e)) from None


def _check_fluid(case: Case, key: str, blk: FluidBlock) -> None:
    """A fluid entry: a box, a flood fill or the inside of a closed shape."""
    from emps.geometry.fluid import inside_shape

    d, l0 = case.case.dim, case.resolution.l0
    if blk.kind == "box":
        _unused(blk, key, "a box", ("file", "points", "scale", "rotation", "translation", "seed", "level"))
        if blk.min is None or blk.max is None:
            raise BadKey(key, "a box needs min and max")
        _check_block(case, key, blk, "fluid block", l0, f"fluid block is thinner than one particle spacing l0 = {l0}")
    elif blk.kind == "flood":
        _unused(blk, key, "a flood fill", ("file", "points", "scale", "rotation", "translation", "min", "max"))
        if blk.seed is None or blk.level is None:
            raise BadKey(key, "a flood fill needs seed (a point in the water) and level")
        if len(blk.seed) != d:
            raise BadKey(f"{key}.seed", f"needs {d} components")
        tank = case.geometry.tank
        if any(not (0 < c < t) for c, t in zip(blk.seed, tank)) or blk.seed[-1] >= blk.level:
            raise BadKey(f"{key}.seed", f"{blk.seed} must lie inside the tank {tank}, below the level")
        if not (l0 <= blk.level <= tank[-1] + 1e-9):
            raise BadKey(f"{key}.level", f"must lie between l0 = {l0} and the tank's height {tank[-1]}")
    else:
        _unused(blk, key, "the inside of a shape", ("min", "max", "seed", "level"))
        _source(blk, key, d)
        try:
            inside_shape(case, blk)
        except ValueError as e:
            raise BadKey(key, str(e)) from None


def check_case(case: Case) -> None:
    """The checks across sections of a validated case (the keys named in the errors)."""
    d = case.case.dim
    if len(case.fluid.gravity) != d:
        raise BadKey("fluid.gravity", f"needs {d} components for a {d}D case")
    if len(case.geometry.tank) != d:
        raise BadKey("geometry.tank", f"needs {d} components for a {d}D case")
    if not case.geometry.fluid:
        raise BadKey("geometry.fluid", "at least one fluid block is needed")
    l0 = case.resolution.l0
    for b, blk in enumerate(case.geometry.obstacles):
        _check_block(case, f"geometry.obstacles.{b}", blk, "obstacle", 2 * l0,
                           f"obstacle is thinner than two particle spacings 2 l0 = {2 * l0:g}")
    for key, v, plain, sums in (("density.model", case.density.model, "summation", "divergence"),
                                ("shifting.model", case.shifting.model, "none", "concentration gradient")):
        if case.wall.model != "particles" and v != plain:
            raise BadKey(key, f"{v!r} needs wall.model = 'particles' (its {sums} needs the wall's particles; "
                         f"the {case.wall.model} wall has functions instead)")
    if case.run.device == "cuda" and case.motion:
        raise BadKey("motion", "moving walls are not supported with run.device = \"cuda\" yet (the GPU "
                     "engine bins the wall particles once); run them on the CPU")
    if case.run.device == "cuda" and case.wall.model != "particles":
        raise BadKey("wall.model", f"{case.wall.model!r} is not supported with run.device = \"cuda\" (the GPU "
                     "engine has the multi-layer wall, wall.model = \"particles\", only)")
    if any(t < 2 * case.resolution.l0 for t in case.geometry.tank):
        raise BadKey("resolution.l0", "particle spacing is larger than half the tank")
    _check_walls(case)
    for b, blk in enumerate(case.geometry.fluid):
        _check_fluid(case, f"geometry.fluid.{b}", blk)
    names = set()
    for k, pr in enumerate(case.probes):
        if pr.name in names:
            raise BadKey(f"probes.{k}.name", f"duplicate probe name {pr.name!r}")
        names.add(pr.name)
        need = d - 1 if pr.kind == "level" else d
        if pr.point is not None and len(pr.point) != need:
            what = " (the gauge's horizontal position)" if pr.kind == "level" else ""
            raise BadKey(f"probes.{k}.point", f"needs {need} components{what}")
        # in the tank (its faces included: a sensor on a wall face sits on them); a level
        # probe's point is horizontal, so only the horizontal sides count
        tank = case.geometry.tank[:need]
        if pr.point is not None and any(not (-1e-9 <= c <= t + 1e-9) for c, t in zip(pr.point, tank)):
            raise BadKey(f"probes.{k}.point", f"{pr.point} lies outside the tank {list(tank)} "
                         "(a probe must lie inside the tank or on its faces)")
        if pr.normal is not None and (len(pr.normal) != d or not any(pr.normal)):
            raise BadKey(f"probes.{k}.normal", f"needs {d} components, not all zero")
        if pr.kind == "runup":
            slopes = [w.name for w in case.geometry.walls if w.kind == "slope"]
            if pr.wall not in slopes:
                raise BadKey(f"probes.{k}.wall", f"{pr.wall!r} is not a slope of geometry.walls (the slopes: "
                             f"{', '.join(slopes) if slopes else 'none'})")
    _check_forces(case)
    _check_motion(case)


def _check_motion(case: Case) -> None:
    """``motion``: a known, movable part each (box obstacles and geometry.walls, not the tank),
    once; the keys of its kind; the particle wall."""
    from emps.walls.motion import KIND_KEYS, motion_law

    d = case.case.dim
    movable = [ob.name for ob in case.geometry.obstacles if ob.name] + [w.name for w in case.geometry.walls]
    seen = set()
    for k, m in enumerate(case.motion):
        key = f"motion.{k}"
        if case.wall.model != "particles":
            raise BadKey(key, "moving walls are moving wall particles: they need wall.model = \"particles\"")
        if m.part.startswith("tank."):
            raise BadKey(f"{key}.part", "the tank's faces do not move; make the moving part a box obstacle "
                         "([[geometry.obstacles]] with a name) or a geometry.walls entry")
        if m.part not in movable:
            raise BadKey(f"{key}.part", f"unknown part {m.part!r}; the parts that can move: "
                         f"{', '.join(movable) or 'none (name a box obstacle or add a geometry.walls entry)'}")
        if m.part in seen:
            raise BadKey(f"{key}.part", f"part {m.part!r} already has a motion")
        seen.add(m.part)
        need, allowed = KIND_KEYS[m.kind]
        for n in ("stroke", "angle", "period", "ramp", "direction", "hinge", "axis", "height", "depth", "file"):
            v = getattr(m, n)
            if v is None and n in need and not (n == "axis" and d == 2):
                raise BadKey(f"{key}.{n}", f"a {m.kind} motion needs {n}")
            if v is not None and n not in allowed:
                raise BadKey(f"{key}.{n}", f"a {m.kind} motion does not take {n}")
        if m.axis is not None and d == 2:
            raise BadKey(f"{key}.axis", "a 2D rotation is about the axis out of the plane: leave axis out")
        for n in ("direction", "hinge", "axis"):
            v = getattr(m, n)
            if v is not None and len(v) != d:
                raise BadKey(f"{key}.{n}", f"needs {d} components")
            if v is not None and n != "hinge" and not any(v):
                raise BadKey(f"{key}.{n}", "must not be all zero")
        try:
            motion_law(m, d, case.fluid.gravity)
        except ValueError as e:
            raise BadKey(f"{key}.file" if m.kind == "file" else key, str(e)) from None


def _check_forces(case: Case) -> None:
    """``output.forces`` and the moment points: known, unique part names (a forces.csv column each)."""
    from emps.walls.multilayer import TANK_FACES, part_names

    d, oc = case.case.dim, case.output
    if oc.moment_point is not None and len(oc.moment_point) != d:
        raise BadKey("output.moment_point", f"needs {d} components")
    for name, pt in oc.moment_points.items():
        if len(pt) != d:
            raise BadKey(f"output.moment_points.{name}", f"needs {d} components")
    if oc.forces == []:
        raise BadKey("output.forces", "an empty list: give part names, or true or false")
    if not oc.forces and not oc.moment_points:
        return
    if case.wall.model != "particles":
        key = "output.forces" if oc.forces else "output.moment_points"
        raise BadKey(key, "forces on wall parts are summed over wall particles: they need "
                     "wall.model = \"particles\"")
    sources = ([None] * len(TANK_FACES[d])
               + [f"geometry.obstacles.{k}.name" for k in range(len(case.geometry.obstacles))]
               + [f"geometry.walls.{k}.name" for k in range(len(case.geometry.walls))])
    names = part_names(d, case.geometry.obstacles, case.geometry.walls)
    seen = set()
    for name, key in zip(names, sources):
        if key is not None and (not name or name != name.strip() or any(c in name for c in ",\"'")
                                or not name.isprintable()):
            raise BadKey(key, f"wall part name {name!r} must be non-empty, without leading or trailing "
                         "spaces, commas, quotes or control characters (a forces.csv column)")
        if name in seen:
            raise BadKey(key, f"wall part name {name!r} is taken (the parts: {', '.join(names)})")
        seen.add(name)
    if isinstance(oc.forces, list):
        for k, name in enumerate(oc.forces):
            if name not in seen:
                raise BadKey(f"output.forces.{k}", f"unknown wall part {name!r}; the parts: {', '.join(names)}")
            if name in oc.forces[:k]:
                raise BadKey(f"output.forces.{k}", f"wall part {name!r} is listed twice")
    for name in oc.moment_points:
        if name not in seen:
            raise BadKey(f"output.moment_points.{name}", f"unknown wall part {name!r}; the parts: "
                         f"{', '.join(names)}")
