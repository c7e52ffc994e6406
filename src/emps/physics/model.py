"""What every model of the method has in common: its case section, its registry, its context.

A *model* is one class of a *family* (pressure law, gradient, Laplacian, number density, free
surface, collision, shifting). The class owns three things:

- ``Config``: its case section, a strict pydantic model whose ``model`` key is the class's
  ``name`` (a ``Literal``); the case schema joins a family's sections into a discriminated union
  on ``model`` (``emps.case.sections``), so a key of another model is refused by name;
- ``__init__(cfg, ctx)``: its derived constants, from its section ``cfg`` and the run's shared
  numbers ``ctx`` (``Context``), with the formulas' arithmetic in one place;
- ``params()``: those constants as the family's named tuple of plain numbers, each field named
  after the family (``collision_range``); the step's ``StepParams`` is the shared numbers and
  these records' fields side by side (``emps.stepper.params``), so the compiled code reads
  ``prm.collision_range``. (One flat record rather than nested ones: numba's parallel loops
  take a named tuple of numbers, not a named tuple of named tuples.)

A family's registry (``Family``) maps names to classes; ``@FAMILY.register`` adds one. The
compiled code branches on ``code``, an integer constant of the run.
"""

from __future__ import annotations

from typing import Any, ClassVar, NamedTuple

from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    """A strict case section (``emps.case.sections``): unknown keys are errors; inf and nan are
    never a valid physical input (TOML allows them); a number must be a number (an integer is
    accepted where a float is expected, but neither a string such as "0.01" nor a boolean), a
    boolean true or false, an integer an integer (not 3.0), a list a list (``load_case`` turns
    Python tuples and numpy scalars into lists and plain numbers first)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


class Context(NamedTuple):
    """The run's shared numbers a model derives its constants from (SI units)."""

    dim: int
    l0: float  #: m
    rho: float  #: kg/m^3
    sound_speed: float  #: m/s: the case's (while the pressure model is built), then the run's
    bulk_modulus: float  #: Pa, the pressure model's (0 while it is built)
    gravity: tuple  #: m/s^2, three components (the third 0 in 2D)
    c_density: Any  #: ``kernel.LatticeConstants`` of the number density's radius
    c_gradient: Any
    c_laplacian: Any
    radius_density: float  #: re / l0 of the number density


class Model:
    """The base of every model class (see the module's docstring)."""

    name: ClassVar[str] = ""
    code: ClassVar[int] = -1
    Config: ClassVar[type[Section]]

    def __init__(self, cfg: Section, ctx: Context):
        self.cfg = cfg

    def params(self) -> NamedTuple:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:
        return {"model": self.name}


class Family(dict):
    """The registry of one family: name -> model class, in registration order.

    ``what`` names the family in messages ("collision"), ``default`` is the model of a section
    that names none."""

    def __init__(self, what: str, default: str):
        super().__init__()
        self.what = what
        self.default = default

    def register(self, cls: type[Model]) -> type[Model]:
        field = cls.Config.model_fields.get("model")
        if field is None or field.default != cls.name:
            raise TypeError(f"{cls.__name__}.Config needs model: Literal[{cls.name!r}] = {cls.name!r}")
        if any(c.code == cls.code for n, c in self.items() if n != cls.name):
            raise TypeError(f"{self.what} model code {cls.code} is taken")
        self[cls.name] = cls
        return cls

    def build(self, cfg: Section, ctx: Context) -> Model:
        """The model object of the section ``cfg``."""
        return self[cfg.model](cfg, ctx)

    def code_of(self, name: str) -> int:
        return self[name].code
