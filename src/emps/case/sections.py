"""The case's sections: what a case file may say, declared as strict, frozen pydantic models.

A case is a TOML file (built-in ones live in ``emps/cases``; loading and ``--set``:
``emps.case.loading``). Every key is documented in the README ("Case-file reference"). The
sections of the model families (``[pressure]``, ``[density]``, ``[surface]``, ``[shifting]``,
``[gradient]``, ``[laplacian]``, ``[collision]``) are not declared here: each model class owns its
section (``Config``, beside its code in ``emps.physics``), and ``family_section`` joins a family's
sections into a discriminated union on ``model``, so that a key of another model is refused by
name. The checks across sections (some read meshes) are ``emps.case.checks``.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BeforeValidator, Field, field_validator, model_validator

from emps.case.checks import check_case
from emps.physics.collision import COLLISION_MODELS
from emps.physics.density import DENSITY_MODELS
from emps.physics.model import Family, Section
from emps.physics.operators import GRADIENT_MODELS, LAPLACIAN_MODELS
from emps.physics.pressure import PRESSURE_MODELS
from emps.physics.shifting import SHIFTING_MODELS
from emps.physics.surface import SURFACE_MODELS
from emps.walls import WALL_MODELS

Positive = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]

#: the model families by their section's name
FAMILIES: dict[str, Family] = {"pressure": PRESSURE_MODELS, "density": DENSITY_MODELS, "surface": SURFACE_MODELS,
                               "shifting": SHIFTING_MODELS, "gradient": GRADIENT_MODELS,
                               "laplacian": LAPLACIAN_MODELS, "collision": COLLISION_MODELS}


def family_section(family: Family):
    """The type of a family's section: its models' ``Config`` sections as a union discriminated by
    ``model`` (a section without ``model`` is the family's default model's)."""

    def default_model(v):
        return {"model": family.default, **v} if isinstance(v, dict) and "model" not in v else v

    configs = tuple(cls.Config for cls in family.values())
    if len(configs) == 1:
        return Annotated[configs[0], BeforeValidator(default_model)]
    union = Union[configs]  # noqa: UP007 (a run-time tuple of types)
    return Annotated[union, Field(discriminator="model"), BeforeValidator(default_model)]


def _one_of(registry: dict, what: str):
    """The validator of a section's ``model`` key: one of the names of ``registry``."""

    def known(cls, v):
        if v not in registry:
            raise ValueError(f"unknown {what} model {v!r}; choose one of {', '.join(registry)}")
        return v

    return field_validator("model")(classmethod(known))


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


class WallCfg(Section):
    model: str = "particles"
    layers: Annotated[int, Field(ge=1, le=20)] | None = None  #: total wall + dummy layers (default: derived)
    # one-layer wall only (walls/one_layer/, docs/method.md)
    density_function: Literal["exact", "polynomial"] = "exact"  #: removed layers' density: lattice sum or eq 19/21
    polynomial_file: str | None = None  #: JSON written by `emps wallfit` (default: fitted at set-up)
    table_resolution: Annotated[int, Field(ge=2, le=64)] | None = None  #: table nodes per l0 (default 32 2D, 8 3D)
    #: in l0, f_imp distance (default: half the collision model's distance or range)
    min_distance: Annotated[float, Field(gt=0, lt=0.5)] | None = None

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
    obstacles: list[Box] = []  #: m, solid boxes inside the tank (geometry/obstacles.py)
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
    pressure: family_section(PRESSURE_MODELS) = PRESSURE_MODELS[PRESSURE_MODELS.default].Config()
    density: family_section(DENSITY_MODELS) = DENSITY_MODELS[DENSITY_MODELS.default].Config()
    surface: family_section(SURFACE_MODELS) = SURFACE_MODELS[SURFACE_MODELS.default].Config()
    shifting: family_section(SHIFTING_MODELS) = SHIFTING_MODELS[SHIFTING_MODELS.default].Config()
    gradient: family_section(GRADIENT_MODELS) = GRADIENT_MODELS[GRADIENT_MODELS.default].Config()
    laplacian: family_section(LAPLACIAN_MODELS) = LAPLACIAN_MODELS[LAPLACIAN_MODELS.default].Config()
    collision: family_section(COLLISION_MODELS) = COLLISION_MODELS[COLLISION_MODELS.default].Config()
    wall: WallCfg = WallCfg()
    neighbours: NeighboursCfg = NeighboursCfg()
    geometry: GeometryCfg
    probes: list[Probe] = []
    motion: list[MotionCfg] = []  #: moving wall parts (walls/motion.py)
    output: OutputCfg = OutputCfg()
    stability: StabilityCfg = StabilityCfg()
    checkpoint: CheckpointCfg = CheckpointCfg()
    limits: LimitsCfg = LimitsCfg()

    @model_validator(mode="after")
    def _consistent(self):
        check_case(self)
        return self
