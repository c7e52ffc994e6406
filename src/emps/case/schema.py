"""Case files: TOML validated into a frozen, typed configuration.

A case is a TOML file (built-in ones live in ``emps/cases``). Every key is documented in the README
("Case-file reference"). ``--set a.b=VALUE`` overrides any key by its dotted name; VALUE is read as
a TOML value, and a bare word as a string. Errors are raised as ``CaseError`` with one line that
names the key and what is wrong.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from emps.errors import CaseError
from emps.physics.density import DENSITY_MODELS, SHIFTING_MODELS, SURFACE_MODELS
from emps.physics.operators import GRADIENT_MODELS, LAPLACIAN_MODELS
from emps.physics.pairs import COLLISION_MODELS
from emps.physics.pressure import PRESSURE_MODELS
from emps.walls import WALL_MODELS

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]


def _one_of(registry: dict, what: str):
    """The validator of a section's ``model`` key: one of the names of ``registry``."""

    def known(cls, v):
        if v not in registry:
            raise ValueError(f"unknown {what} model {v!r}; choose one of {', '.join(registry)}")
        return v

    return field_validator("model")(classmethod(known))


class Section(BaseModel):
    # inf and nan are never a valid physical input (TOML allows them; they would run forever or blow up).
    # Strict types: a number must be a number (an integer is accepted where a float is expected, but
    # neither a string such as "0.01" nor a boolean), a boolean must be true or false, an integer
    # must be an integer (not 3.0), a list a list; ``load_case`` turns Python tuples and numpy
    # scalars into lists and plain numbers first, so the Python API takes them.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


class CaseInfo(Section):
    name: str = "case"  #: also the default output folder name, so no path separators
    description: str = ""
    dim: Literal[2, 3] = 2

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v):
        if not v or len(v) > 100 or v in (".", "..") or any(c in v for c in "/\\") or not v.isprintable():
            raise ValueError("must be 1 to 100 printable characters, without '/' or '\\', usable as a folder name")
        return v


class TimeCfg(Section):
    end: Positive = 1.0  #: s, simulated end time
    cfl: Annotated[float, Field(gt=0, le=1)] = 0.2  #: dt <= cfl * l0 / (c + |u|max)
    viscous_number: Annotated[float, Field(gt=0, le=0.5)] = 0.125  #: dt <= k l0^2 / nu
    fixed_step: Positive | None = None  #: s; when set, dt is fixed (and must satisfy the limits)
    max_step: Positive | None = None  #: s, upper bound of the adaptive step
    max_steps: Annotated[int, Field(ge=0)] = 0  #: stop after this many steps in all (0: no limit)


class FluidCfg(Section):
    density: Positive = 1000.0  #: kg/m^3
    viscosity: NonNeg = 1e-6  #: kinematic, m^2/s
    gravity: list[float] = [0.0, -9.8]  #: m/s^2, one component per dimension
    sound_speed: Positive = 20.0  #: m/s, numerical sound speed


class ResolutionCfg(Section):
    l0: Positive = 0.012  #: m, particle spacing


class KernelCfg(Section):
    radius_density: Annotated[float, Field(gt=1, le=8)] = 3.5  #: re / l0 for eq 5
    radius_gradient: Annotated[float, Field(gt=1, le=8)] = 3.5  #: re / l0 for eq 7 / 13
    radius_laplacian: Annotated[float, Field(gt=1, le=8)] = 3.5  #: re / l0 for eq 8 / 17


class PressureCfg(Section):
    model: str = "hyperbolic"
    surface_threshold: Annotated[float, Field(gt=0, lt=1)] = 0.97  #: beta
    delta: Annotated[float, Field(gt=0, le=5)] = 0.25  #: Delta of eq 18
    reference_pressure: NonNeg | None = None  #: P0 of eq 18, Pa (default: see docs)
    zero_pressure_ratio: Annotated[float, Field(gt=0, lt=1)] = 0.99  #: n_fs / n0 (docs/method.md)
    #: alpha: fluid P <- (1 - alpha) P + alpha * kernel average of the neighbours' P (docs/method.md);
    #: 0 is the report's method; below 1, since the average alone leaves particle-pair modes unresisted
    smoothing: Annotated[float, Field(ge=0, lt=1)] = 0.0

    _known = _one_of(PRESSURE_MODELS, "pressure")


class DensityCfg(Section):
    model: str = "summation"  #: ``physics.density.DENSITY_MODELS``
    diffusion: Annotated[float, Field(ge=0, le=1)] = 0.1  #: delta of the continuity model's diffusion term

    _known = _one_of(DENSITY_MODELS, "density")


class SurfaceCfg(Section):
    model: str = "number-density"  #: ``physics.density.SURFACE_MODELS``
    asymmetry: Annotated[float, Field(gt=0, le=1)] = 0.5  #: alpha: |F| > alpha F_flat (``asymmetry`` model)

    _known = _one_of(SURFACE_MODELS, "free-surface")


class ShiftingCfg(Section):
    model: str = "none"  #: ``physics.density.SHIFTING_MODELS``
    coefficient: Annotated[float, Field(gt=0, le=0.5)] = 0.01  #: A of the Fickian shift -A l0^2 grad C

    _known = _one_of(SHIFTING_MODELS, "shifting")


class GradientCfg(Section):
    model: str = "sum"

    _known = _one_of(GRADIENT_MODELS, "gradient")


class LaplacianCfg(Section):
    model: str = "standard"

    _known = _one_of(LAPLACIAN_MODELS, "Laplacian")


class CollisionCfg(Section):
    model: str = "fixed"  #: ``physics.pairs.COLLISION_MODELS``
    distance: Annotated[float, Field(gt=0, le=1)] = 0.5  #: in l0 (fixed: the collision distance; dynamic: the range)
    restitution: Annotated[float, Field(ge=0, le=1)] = 0.2
    # dynamic collision (DPC) only: p_b = chi min(max(lambda |P_i + P_j|, min), lambda P_max)
    background: Annotated[float, Field(ge=0, le=1)] = 0.01  #: lambda
    background_min: NonNeg = 0.0  #: Pa, the floor of the background pressure

    _known = _one_of(COLLISION_MODELS, "collision")


class WallCfg(Section):
    model: str = "particles"
    layers: Annotated[int, Field(ge=1, le=20)] | None = None  #: total wall + dummy layers (default: derived)
    # one-layer wall only (walls/one_layer/, docs/method.md)
    density_function: Literal["exact", "polynomial"] = "exact"  #: removed layers' density: lattice sum or eq 19/21
    polynomial_file: str | None = None  #: JSON written by `emps wallfit` (default: fitted at set-up)
    table_resolution: Annotated[int, Field(ge=2, le=64)] | None = None  #: table nodes per l0 (default 32 2D, 8 3D)
    min_distance: Annotated[float, Field(gt=0, lt=0.5)] | None = None  #: in l0, f_imp distance (default collision.distance / 2)

    _known = _one_of(WALL_MODELS, "wall")


class NeighboursCfg(Section):
    interval: Annotated[int, Field(ge=1, le=1000)] = 12  #: steps between list rebuilds
    skin: Annotated[float, Field(ge=0, le=5)] = 0.6  #: in l0


class Box(Section):
    min: list[float]
    max: list[float]
    name: str | None = None  #: obstacles: the wall part's name in forces.csv (default obstacle.<k>)


class Placed(Section):
    """A shape from a file or a point list, placed in the tank (geometry/transform.py, docs/geometry.md)."""

    #: 3D: a triangle mesh (STL, OBJ, PLY, ...); 2D: a CSV polyline (x, z); relative to the case file
    file: str | None = None
    points: list[list[float]] | None = None  #: 2D: the polyline's points [[x, z], ...] (instead of file)
    scale: Positive | list[Positive] | None = None  #: one factor or one per axis (default 1)
    rotation: float | list[float] | None = None  #: degrees: 2D one angle about z; 3D [rx, ry, rz], extrinsic x-y-z
    translation: list[float] | None = None  #: m

    def _source(self, key: str, d: int) -> None:
        """Exactly one of file and points (points in 2D only), and the placement's components."""
        if (self.file is None) == (self.points is None):
            raise _KeyError(key, "give either file or points" if d == 2 else "needs file (a triangle mesh)")
        if d == 3 and self.points is not None:
            raise _KeyError(f"{key}.points", "a 3D shape is a mesh file: use file")
        if self.points is not None and any(len(p) != 2 for p in self.points):
            raise _KeyError(f"{key}.points", "each point needs 2 components [x, z]")
        if isinstance(self.scale, list) and len(self.scale) != d:
            raise _KeyError(f"{key}.scale", f"needs one number or {d} components")
        if d == 2 and isinstance(self.rotation, list):
            raise _KeyError(f"{key}.rotation", "a 2D rotation is one angle (degrees about z)")
        if d == 3 and self.rotation is not None and (not isinstance(self.rotation, list) or len(self.rotation) != 3):
            raise _KeyError(f"{key}.rotation", "a 3D rotation is three angles [rx, ry, rz] (degrees)")
        if self.translation is not None and len(self.translation) != d:
            raise _KeyError(f"{key}.translation", f"needs {d} components")

    def _unused(self, key: str, what: str, names) -> None:
        for n in names:
            if getattr(self, n) is not None:
                raise _KeyError(f"{key}.{n}", f"{what} does not take {n}")

    @property
    def placement(self) -> tuple:
        """(scale, rotation, translation); None: no rotation, no translation."""
        return 1.0 if self.scale is None else self.scale, self.rotation, self.translation


class FluidBlock(Placed):
    """A fluid region (geometry/fluid.py): a box, a flood fill below a level, or the inside of a shape."""

    kind: Literal["box", "flood", "inside"] = "box"
    min: list[float] | None = None  #: box: m
    max: list[float] | None = None  #: box: m
    seed: list[float] | None = None  #: flood: m, a point in the water
    level: float | None = None  #: flood: m, the still-water level


class WallEntry(Placed):
    """A wall from geometry (geometry/shapes.py, geometry/slope.py; multi-layer wall only)."""

    name: str  #: unique among geometry.walls
    kind: Literal["solid", "surface", "slope"]
    #: surface: a point (m) on the fluid's side, or "normals" (the fluid is where the normals point)
    fluid_side: list[float] | Literal["normals"] | None = None
    toe: float | None = None  #: slope: m, the x where the plane leaves the floor
    angle: Annotated[float, Field(gt=0, lt=90)] | None = None  #: slope: degrees above the horizontal
    rises: Literal["+x", "-x"] | None = None  #: slope: the direction it rises in (default "+x")


class GeometryCfg(Section):
    tank: list[Positive]  #: m, inner size of the tank (origin at the inner bottom-left corner)
    fluid: list[FluidBlock]
    obstacles: list[Box] = []  #: m, solid boxes inside the tank (walls/obstacles.py)
    walls: list[WallEntry] = []  #: walls from meshes, polylines and slopes (docs/geometry.md)


class Probe(Section):
    name: str  #: a column of probes.csv: unique, not "t", without commas, quotes or control characters
    kind: Literal["pressure", "front", "level", "runup"]
    point: list[float] | None = None  #: m; pressure: the point; level: its horizontal position (d - 1)
    #: runup: the name of the ``slope`` entry of geometry.walls the water runs up (outputs/probes.py)
    wall: str | None = None
    #: runup: m, the still-water level the reading is measured from (default: the top of the initial fluid)
    level: float | None = None
    #: pressure probe on a wall face: the face's normal into the fluid; only the fluid particles on
    #: that side of the face's plane count (docs/method.md, "Probes")
    normal: list[float] | None = None
    #: pressure probe: the diameter of the sensor's face (m), read as the mean over it (a segment in
    #: 2D, a disc in 3D, across ``normal``, which it needs; docs/method.md, "Probes")
    diameter: Positive | None = None

    @field_validator("name")
    @classmethod
    def _csv_safe(cls, v):
        if not v or len(v) > 100 or v != v.strip():
            raise ValueError("must be 1 to 100 characters, without leading or trailing spaces (a probes.csv column)")
        if any(c in v for c in ",\"'") or not v.isprintable():
            raise ValueError("must not hold a comma, a quote or a control character such as a newline "
                             "(a probes.csv column)")
        if v == "t":
            raise ValueError("'t' is the time column of probes.csv; choose another name")
        return v

    @model_validator(mode="after")
    def _point(self):
        if self.kind in ("pressure", "level") and self.point is None:
            raise ValueError(f"a {self.kind} probe needs a point")
        if self.kind == "runup":
            if self.wall is None:
                raise ValueError("a runup probe needs wall: the name of a slope of geometry.walls")
            if self.point is not None:
                raise ValueError("a runup probe takes no point (it reads the whole slope named by wall)")
        elif self.wall is not None or self.level is not None:
            raise ValueError(f"only a runup probe takes {'wall' if self.wall is not None else 'level'}")
        if self.normal is not None and self.kind != "pressure":
            raise ValueError("only a pressure probe takes a normal")
        if self.diameter is not None and (self.kind != "pressure" or self.normal is None):
            raise ValueError("a diameter needs a pressure probe with a normal (the sensor face lies across it)")
        return self


class OutputCfg(Section):
    probe_interval: Positive = 0.005  #: s
    vtu_interval: Positive = 0.05  #: s
    snapshot_interval: Positive = 0.25  #: s (PNG pictures)
    vtu: bool = True
    snapshots: bool = True
    #: animation.mp4 (or .gif) of the VTU frames at the end of the run (outputs/animation.py; needs vtu)
    animation: bool = True
    #: forces.csv: the fluid's force and moment on wall parts at every probe time (outputs/forces.py;
    #: docs/method.md, "Forces on wall parts"): true (every part), false, or a list of part names
    forces: bool | list[str] = False
    moment_point: list[float] | None = None  #: m, the point moments are taken about (default: the origin)
    #: m, a moment point per part name (instead of moment_point for that part)
    moment_points: dict[str, list[float]] = {}

    @field_validator("forces", mode="before")
    @classmethod
    def _forces_kind(cls, v):
        if not (isinstance(v, bool) or (isinstance(v, list) and all(isinstance(n, str) for n in v))):
            raise ValueError("must be true, false or a list of wall part names (strings)")
        return v

    def force_parts(self, names: list[str]) -> list[str]:
        """The parts written to forces.csv, of all the case's part ``names``."""
        if self.forces is True:
            return list(names)
        return list(self.forces) if self.forces else []

    def moment_point_of(self, part: str, d: int) -> list[float]:
        """The point (m) moments of ``part`` are taken about."""
        return self.moment_points.get(part, self.moment_point or [0.0] * d)


class MotionCfg(Section):
    """A prescribed rigid motion of a named wall part (walls/motion.py, docs/method.md "Moving walls")."""

    part: str  #: the name of a box obstacle (``geometry.obstacles.name``) or of a ``geometry.walls`` entry
    kind: Literal["piston", "flap", "solitary", "file"]
    start: NonNeg = 0.0  #: s, the motion starts then (the part is at rest before)
    stroke: Positive | None = None  #: piston: m, peak to peak
    angle: Positive | None = None  #: flap: degrees, peak to peak
    period: Positive | None = None  #: piston, flap: s
    ramp: NonNeg | None = None  #: piston, flap: s, the amplitude grows from 0 to 1 over it (default one period)
    #: piston, solitary: the direction of travel; flap: the way the part above the hinge leans first (default +x)
    direction: list[float] | None = None
    hinge: list[float] | None = None  #: flap, file with angle: m, a point on the rotation axis
    axis: list[float] | None = None  #: 3D flap, file with angle: the rotation axis (2D: out of the plane)
    height: Positive | None = None  #: solitary: m, the wave height H
    depth: Positive | None = None  #: solitary: m, the still-water depth d at the paddle
    file: str | None = None  #: file: CSV, header t[, x, y, z][, angle]: displacement (m), angle (degrees)


class StabilityCfg(Section):
    max_velocity: Positive | None = None  #: m/s, default 2 * sound speed
    max_out_fraction: Annotated[float, Field(ge=0, le=1)] = 0.05


class CheckpointCfg(Section):
    every_steps: Annotated[int, Field(ge=0)] = 0  #: write a checkpoint every N steps (0: off)
    every_seconds: NonNeg = 120.0  #: and every M seconds of wall time (0: off)
    keep: Annotated[int, Field(ge=1, le=100)] = 2  #: checkpoints kept (the newest ones)


class LimitsCfg(Section):
    max_memory_gb: Positive | None = None  #: GB (1e9 bytes) a run may use; default: the machine's available memory


class RunCfg(Section):
    #: where the steps run: ``cpu`` (the numba engine, emps.stepper) or ``cuda`` (one NVIDIA GPU,
    #: emps.gpu: needs the ``cuda`` extra; multi-layer particle wall only)
    device: Literal["cpu", "cuda"] = "cpu"


class Case(Section):
    case: CaseInfo = CaseInfo()
    run: RunCfg = RunCfg()
    time: TimeCfg = TimeCfg()
    fluid: FluidCfg = FluidCfg()
    resolution: ResolutionCfg = ResolutionCfg()
    kernel: KernelCfg = KernelCfg()
    pressure: PressureCfg = PressureCfg()
    density: DensityCfg = DensityCfg()
    surface: SurfaceCfg = SurfaceCfg()
    shifting: ShiftingCfg = ShiftingCfg()
    gradient: GradientCfg = GradientCfg()
    laplacian: LaplacianCfg = LaplacianCfg()
    collision: CollisionCfg = CollisionCfg()
    wall: WallCfg = WallCfg()
    neighbours: NeighboursCfg = NeighboursCfg()
    geometry: GeometryCfg
    probes: list[Probe] = []
    motion: list[MotionCfg] = []  #: moving wall parts (walls/motion.py)
    output: OutputCfg = OutputCfg()
    stability: StabilityCfg = StabilityCfg()
    checkpoint: CheckpointCfg = CheckpointCfg()
    limits: LimitsCfg = LimitsCfg()

    def _check_block(self, key: str, blk: Box | FluidBlock, what: str, thinnest: float, thin_msg: str) -> None:
        """A box (fluid block or obstacle): d components, min < max, inside the tank, not too thin."""
        d, tank = self.case.dim, self.geometry.tank
        if len(blk.min) != d or len(blk.max) != d:
            raise _KeyError(key, f"min and max need {d} components")
        if any(lo >= hi for lo, hi in zip(blk.min, blk.max)):
            raise _KeyError(key, "min must be below max in every direction")
        tol = 1e-9
        if any(lo < -tol or hi > t + tol for lo, hi, t in zip(blk.min, blk.max, tank)):
            raise _KeyError(key, f"{what} {blk.min}..{blk.max} lies outside the tank {tank}")
        if any(hi - lo < thinnest * (1 - 1e-9) for lo, hi in zip(blk.min, blk.max)):
            raise _KeyError(key, thin_msg)

    def _check_walls(self) -> None:
        """``geometry.walls``: names, keys per kind, and the shapes themselves (read and checked)."""
        from emps.geometry.layers import wall_shape

        d, names = self.case.dim, set()
        if self.geometry.walls and self.wall.model != "particles":
            raise _KeyError("geometry.walls", "walls from meshes, polylines and slopes are laid as particle "
                            "layers: they need wall.model = \"particles\"")
        for k, w in enumerate(self.geometry.walls):
            key = f"geometry.walls.{k}"
            if w.name in names:
                raise _KeyError(f"{key}.name", f"duplicate wall name {w.name!r}")
            names.add(w.name)
            if w.kind == "slope":
                w._unused(key, "a slope", ("file", "scale", "rotation", "translation", "fluid_side"))
                if (w.points is None) == (w.angle is None or w.toe is None):
                    raise _KeyError(key, "a slope takes toe and angle, or two points [[x, z], [x, z]]")
                if w.points is not None and (len(w.points) != 2 or any(len(p) != 2 for p in w.points)):
                    raise _KeyError(f"{key}.points", "a slope's points are two [x, z] pairs")
                if w.points is not None:
                    w._unused(key, "a slope given by points", ("toe", "angle", "rises"))
            else:
                w._unused(key, f"a {w.kind}", ("toe", "angle", "rises"))
                w._source(key, d)
                if w.kind == "solid":
                    w._unused(key, "a solid", ("fluid_side",))
                elif w.fluid_side is None:
                    raise _KeyError(key, "a surface needs fluid_side: a point in the fluid, or \"normals\"")
                elif isinstance(w.fluid_side, list) and len(w.fluid_side) != d:
                    raise _KeyError(f"{key}.fluid_side", f"needs {d} components (a point in the fluid)")
            try:
                wall_shape(self, w)
            except ValueError as e:
                raise _KeyError(key, str(e)) from None

    def _check_fluid(self, key: str, blk: FluidBlock) -> None:
        """A fluid entry: a box, a flood fill or the inside of a closed shape."""
        from emps.geometry.fluid import inside_shape

        d, l0 = self.case.dim, self.resolution.l0
        if blk.kind == "box":
            blk._unused(key, "a box", ("file", "points", "scale", "rotation", "translation", "seed", "level"))
            if blk.min is None or blk.max is None:
                raise _KeyError(key, "a box needs min and max")
            self._check_block(key, blk, "fluid block", l0, f"fluid block is thinner than one particle spacing l0 = {l0}")
        elif blk.kind == "flood":
            blk._unused(key, "a flood fill", ("file", "points", "scale", "rotation", "translation", "min", "max"))
            if blk.seed is None or blk.level is None:
                raise _KeyError(key, "a flood fill needs seed (a point in the water) and level")
            if len(blk.seed) != d:
                raise _KeyError(f"{key}.seed", f"needs {d} components")
            tank = self.geometry.tank
            if any(not (0 < c < t) for c, t in zip(blk.seed, tank)) or blk.seed[-1] >= blk.level:
                raise _KeyError(f"{key}.seed", f"{blk.seed} must lie inside the tank {tank}, below the level")
            if not (l0 <= blk.level <= tank[-1] + 1e-9):
                raise _KeyError(f"{key}.level", f"must lie between l0 = {l0} and the tank's height {tank[-1]}")
        else:
            blk._unused(key, "the inside of a shape", ("min", "max", "seed", "level"))
            blk._source(key, d)
            try:
                inside_shape(self, blk)
            except ValueError as e:
                raise _KeyError(key, str(e)) from None

    @model_validator(mode="after")
    def _consistent(self):
        d = self.case.dim
        if len(self.fluid.gravity) != d:
            raise _KeyError("fluid.gravity", f"needs {d} components for a {d}D case")
        if len(self.geometry.tank) != d:
            raise _KeyError("geometry.tank", f"needs {d} components for a {d}D case")
        if not self.geometry.fluid:
            raise _KeyError("geometry.fluid", "at least one fluid block is needed")
        l0 = self.resolution.l0
        for b, blk in enumerate(self.geometry.obstacles):
            self._check_block(f"geometry.obstacles.{b}", blk, "obstacle", 2 * l0,
                              f"obstacle is thinner than two particle spacings 2 l0 = {2 * l0:g}")
        for key, v, plain, sums in (("density.model", self.density.model, "summation", "divergence"),
                                    ("shifting.model", self.shifting.model, "none", "concentration gradient")):
            if self.wall.model != "particles" and v != plain:
                raise _KeyError(key, f"{v!r} needs wall.model = 'particles' (its {sums} needs the wall's particles; "
                                f"the {self.wall.model} wall has functions instead)")
        if self.run.device == "cuda" and self.motion:
            raise _KeyError("motion", "moving walls are not supported with run.device = \"cuda\" yet (the GPU "
                            "engine bins the wall particles once); run them on the CPU")
        if self.run.device == "cuda" and self.wall.model != "particles":
            raise _KeyError("wall.model", f"{self.wall.model!r} is not supported with run.device = \"cuda\" (the GPU "
                            "engine has the multi-layer wall, wall.model = \"particles\", only)")
        if any(t < 2 * self.resolution.l0 for t in self.geometry.tank):
            raise _KeyError("resolution.l0", "particle spacing is larger than half the tank")
        self._check_walls()
        for b, blk in enumerate(self.geometry.fluid):
            self._check_fluid(f"geometry.fluid.{b}", blk)
        names = set()
        for k, pr in enumerate(self.probes):
            if pr.name in names:
                raise _KeyError(f"probes.{k}.name", f"duplicate probe name {pr.name!r}")
            names.add(pr.name)
            need = d - 1 if pr.kind == "level" else d
            if pr.point is not None and len(pr.point) != need:
                what = " (the gauge's horizontal position)" if pr.kind == "level" else ""
                raise _KeyError(f"probes.{k}.point", f"needs {need} components{what}")
            # in the tank (its faces included: a sensor on a wall face sits on them); a level
            # probe's point is horizontal, so only the horizontal sides count
            tank = self.geometry.tank[:need]
            if pr.point is not None and any(not (-1e-9 <= c <= t + 1e-9) for c, t in zip(pr.point, tank)):
                raise _KeyError(f"probes.{k}.point", f"{pr.point} lies outside the tank {list(tank)} "
                                "(a probe must lie inside the tank or on its faces)")
            if pr.normal is not None and (len(pr.normal) != d or not any(pr.normal)):
                raise _KeyError(f"probes.{k}.normal", f"needs {d} components, not all zero")
            if pr.kind == "runup":
                slopes = [w.name for w in self.geometry.walls if w.kind == "slope"]
                if pr.wall not in slopes:
                    raise _KeyError(f"probes.{k}.wall", f"{pr.wall!r} is not a slope of geometry.walls (the slopes: "
                                    f"{', '.join(slopes) if slopes else 'none'})")
        self._check_forces()
        self._check_motion()
        return self

    def _check_motion(self) -> None:
        """``motion``: a known, movable part each (box obstacles and geometry.walls, not the tank),
        once; the keys of its kind; the particle wall."""
        from emps.walls.motion import KIND_KEYS, motion_law

        d = self.case.dim
        movable = [ob.name for ob in self.geometry.obstacles if ob.name] + [w.name for w in self.geometry.walls]
        seen = set()
        for k, m in enumerate(self.motion):
            key = f"motion.{k}"
            if self.wall.model != "particles":
                raise _KeyError(key, "moving walls are moving wall particles: they need wall.model = \"particles\"")
            if m.part.startswith("tank."):
                raise _KeyError(f"{key}.part", "the tank's faces do not move; make the moving part a box obstacle "
                                "([[geometry.obstacles]] with a name) or a geometry.walls entry")
            if m.part not in movable:
                raise _KeyError(f"{key}.part", f"unknown part {m.part!r}; the parts that can move: "
                                f"{', '.join(movable) or 'none (name a box obstacle or add a geometry.walls entry)'}")
            if m.part in seen:
                raise _KeyError(f"{key}.part", f"part {m.part!r} already has a motion")
            seen.add(m.part)
            need, allowed = KIND_KEYS[m.kind]
            for n in ("stroke", "angle", "period", "ramp", "direction", "hinge", "axis", "height", "depth", "file"):
                v = getattr(m, n)
                if v is None and n in need and not (n == "axis" and d == 2):
                    raise _KeyError(f"{key}.{n}", f"a {m.kind} motion needs {n}")
                if v is not None and n not in allowed:
                    raise _KeyError(f"{key}.{n}", f"a {m.kind} motion does not take {n}")
            if m.axis is not None and d == 2:
                raise _KeyError(f"{key}.axis", "a 2D rotation is about the axis out of the plane: leave axis out")
            for n in ("direction", "hinge", "axis"):
                v = getattr(m, n)
                if v is not None and len(v) != d:
                    raise _KeyError(f"{key}.{n}", f"needs {d} components")
                if v is not None and n != "hinge" and not any(v):
                    raise _KeyError(f"{key}.{n}", "must not be all zero")
            try:
                motion_law(m, d, self.fluid.gravity)
            except ValueError as e:
                raise _KeyError(f"{key}.file" if m.kind == "file" else key, str(e)) from None

    def _check_forces(self) -> None:
        """``output.forces`` and the moment points: known, unique part names (a forces.csv column each)."""
        from emps.walls.multilayer import TANK_FACES, part_names

        d, oc = self.case.dim, self.output
        if oc.moment_point is not None and len(oc.moment_point) != d:
            raise _KeyError("output.moment_point", f"needs {d} components")
        for name, pt in oc.moment_points.items():
            if len(pt) != d:
                raise _KeyError(f"output.moment_points.{name}", f"needs {d} components")
        if oc.forces == []:
            raise _KeyError("output.forces", "an empty list: give part names, or true or false")
        if not oc.forces and not oc.moment_points:
            return
        if self.wall.model != "particles":
            key = "output.forces" if oc.forces else "output.moment_points"
            raise _KeyError(key, "forces on wall parts are summed over wall particles: they need "
                            "wall.model = \"particles\"")
        sources = ([None] * len(TANK_FACES[d]) + [f"geometry.obstacles.{k}.name" for k in range(len(self.geometry.obstacles))]
                   + [f"geometry.walls.{k}.name" for k in range(len(self.geometry.walls))])
        names = part_names(d, self.geometry.obstacles, self.geometry.walls)
        seen = set()
        for name, key in zip(names, sources):
            if key is not None and (not name or name != name.strip() or any(c in name for c in ",\"'")
                                    or not name.isprintable()):
                raise _KeyError(key, f"wall part name {name!r} must be non-empty, without leading or trailing "
                                "spaces, commas, quotes or control characters (a forces.csv column)")
            if name in seen:
                raise _KeyError(key, f"wall part name {name!r} is taken (the parts: {', '.join(names)})")
            seen.add(name)
        if isinstance(oc.forces, list):
            for k, name in enumerate(oc.forces):
                if name not in seen:
                    raise _KeyError(f"output.forces.{k}", f"unknown wall part {name!r}; the parts: {', '.join(names)}")
                if name in oc.forces[:k]:
                    raise _KeyError(f"output.forces.{k}", f"wall part {name!r} is listed twice")
        for name in oc.moment_points:
            if name not in seen:
                raise _KeyError(f"output.moment_points.{name}", f"unknown wall part {name!r}; the parts: "
                                f"{', '.join(names)}")


class _KeyError(ValueError):
    def __init__(self, key: str, msg: str):
        super().__init__(msg)
        self.key = key
        self.msg = msg


#: one-line messages of the strict type checks (pydantic's say "Input should be ...")
_STRICT = {"float_type": "must be a number, not a string or a boolean",
           "int_type": "must be an integer, not a string, a boolean or a decimal number",
           "bool_type": "must be true or false, not a number or a string",
           "string_type": "must be a string (in quotes)",
           "list_type": "must be a list [...]"}


def _plain(v: Any) -> Any:
    """Python-API input made TOML-like for the strict schema: tuples become lists, numpy scalars
    plain numbers (so that ``overrides={"geometry.tank": (1.0, 0.5)}`` still works)."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if type(v).__module__ == "numpy" and hasattr(v, "item"):
        if getattr(v, "ndim", 0):
            return _plain(v.tolist())
        return v.item()
    return v


def _format_validation(err: ValidationError) -> str:
    e = err.errors()[0]
    ctx = e.get("ctx") or {}
    exc = ctx.get("error")
    if isinstance(exc, _KeyError):
        return f"key '{exc.key}': {exc.msg}"
    loc = ".".join(str(p) for p in e["loc"])
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if e["type"] == "missing":
        msg = "required key is missing"
    msg = _STRICT.get(e["type"], msg)
    return f"key '{loc}': {msg}" + (f" (got {e['input']!r})" if e["type"] not in ("missing", "extra_forbidden") and not isinstance(e.get("input"), dict | list) else "")


def builtin_cases() -> dict[str, Path]:
    root = resources.files("emps") / "cases"
    return {p.name[:-5]: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def case_file(case: str | Path) -> Path:
    """The file of a built-in case name or a path."""
    cases = builtin_cases()
    if isinstance(case, str) and case in cases:
        return cases[case]
    path = Path(case)
    if not path.exists():
        raise CaseError(f"case '{case}': no such built-in case or file (built-in: {', '.join(sorted(cases))})")
    return path


def resolve_files(data: dict, base: Path) -> None:
    """Make the ``file`` keys of ``geometry.walls``, ``geometry.fluid`` and ``motion`` absolute: a relative one is
    relative to ``base``, the case file's folder (the current folder for a dict)."""
    geo = data.get("geometry")
    geo = geo if isinstance(geo, dict) else {}
    lists = [geo.get(section) for section in ("walls", "fluid")] + [data.get("motion")]
    for entries in lists:
        for entry in entries if isinstance(entries, list) else []:
            if isinstance(entry, dict) and isinstance(entry.get("file"), str) and entry["file"]:
                entry["file"] = str((base / Path(entry["file"]).expanduser()).absolute())


def read_case_dict(case: str | Path) -> tuple[dict, str]:
    """Raw TOML dict of a built-in case name or a path, and the name it is known by."""
    path = case_file(case)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise CaseError(f"case file '{path}': not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CaseError(f"case file '{path}': cannot be read: {e}") from None
    name = data.get("case", {}).get("name") if isinstance(data.get("case"), dict) else None
    return data, name or path.stem


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value, or a bare word read as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict, key: str, value: Any) -> None:
    """Set ``data[a][b]... = value`` for the dotted ``key`` (integer parts index lists)."""
    parts = key.split(".")
    if not key or any(p == "" for p in parts):
        raise CaseError(f"key '{key}': not a valid dotted key")
    node: Any = data
    for k, part in enumerate(parts[:-1]):
        here = ".".join(parts[: k + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CaseError(f"key '{here}': no such list entry")
            node = node[int(part)]
        else:
            if part not in node:
                node[part] = {}
            elif not isinstance(node[part], dict | list):
                raise CaseError(f"key '{here}': is a value, not a section")
            node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise CaseError(f"key '{key}': no such list entry")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise CaseError(f"key '{key}': is a value, not a section")


def load_case(case: str | Path | dict, overrides: dict[str, Any] | list[str] | None = None) -> Case:
    """Load and validate a case: a built-in name, a path to a TOML file, or a dict.

    ``overrides`` is a dict ``{"time.end": 0.5}`` or a list of ``"key=VALUE"`` strings."""
    if isinstance(case, dict):
        import copy

        data, name = copy.deepcopy(case), case.get("case", {}).get("name", "case")
        base = Path.cwd()
    else:
        data, name = read_case_dict(case)
        base = case_file(case).parent
    items: list[tuple[str, Any]] = []
    for o in overrides or []:
        if isinstance(overrides, dict):
            items.append((o, overrides[o]))
        else:
            if "=" not in o:
                raise CaseError(f"--set '{o}': expected KEY=VALUE")
            k, v = o.split("=", 1)
            items.append((k.strip(), parse_value(v.strip())))
    for k, v in items:
        apply_override(data, k, _plain(v))
    data = _plain(data)
    resolve_files(data, base)
    data.setdefault("case", {})
    if isinstance(data["case"], dict):
        data["case"].setdefault("name", name)
    try:
        return Case.model_validate(data)
    except ValidationError as e:
        raise CaseError(_format_validation(e)) from None


def resolved(case: Case) -> dict:
    """The fully resolved case as a plain dict (for summary.json)."""
    return case.model_dump(mode="json")
