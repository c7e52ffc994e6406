"""Limits before allocation: how much memory a case will need, and how much the machine has.

``check_memory(case)`` runs before ``Simulation`` allocates any array. It counts the particles from
the geometry by formula (no array is built), multiplies by the bytes each particle costs, and
refuses a case that needs more than the limit with ``CaseError`` (one line: the estimate, the limit
and where the limit came from; the CLI exits 2).

Bytes per particle (d dimensions, 8-byte floats; m = neighbours in a Verlet list, about the
lattice points in a ball of radius ``max(re) + skin``):

- every particle: position and velocity ``16 d``, kind 1, pressure, number density and the
  minimum-pressure buffer 24, cell sort 16, probe search tree ``2 (8 d + 8)``, VTU export while a
  file is written about 400, PNG snapshot about 200;
- fluid: reference positions of the Verlet list ``8 d``, step buffers ``24 d + 16``;
- fluid and wall (they own a list): offsets and counts 16, indices ``4 m`` twice (the old list is
  still alive while the new one is built);
- set-up, before the particles exist: the tank's wall lattice is built over the whole box around
  the tank, about ``72 + 32 d`` bytes per lattice cell (a Python tuple per cell and index arrays).

The need is the larger of the set-up peak and the running state. The limit is, in order:
``limits.max_memory_gb`` of the case, the environment variable ``EMPS_MAX_MEMORY`` (bytes, or with
a suffix K, M, G, T: ``8G``), or the memory the machine has available (``MemAvailable`` of
``/proc/meminfo``, lowered to a cgroup's ``memory.max`` if one is set; ``os.sysconf`` elsewhere).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

from emps.case.schema import Case, CaseError

#: neighbour indices are int32 (``neighbours.build_verlet``)
MAX_PARTICLES = 2**31 - 1
#: particle counts from this on are not printed as a number (l0 absurdly small for the geometry)
ASTRONOMICAL = 1e15
#: margin on the lattice count of neighbours: compression of the fluid near walls and in impacts
NEIGHBOUR_MARGIN = 1.15


@dataclass(frozen=True)
class MemoryEstimate:
    n_fluid: float  #: upper bound (blocks that overlap are counted twice)
    n_wall: float  #: wall and dummy particles
    neighbours: float  #: per list
    setup_bytes: float
    run_bytes: float

    @property
    def n_total(self) -> float:
        return self.n_fluid + self.n_wall

    @property
    def bytes(self) -> float:
        return max(self.setup_bytes, self.run_bytes)


def _cells(length: float, l0: float) -> float:
    """``geometry.cells`` in floating point (no overflow for absurd sizes)."""
    v = length / l0
    return max(1.0, float(round(v))) if math.isfinite(v) and v < 1e18 else math.inf


def _wall_layers(case: Case) -> int:
    from emps.walls import WALL_MODELS

    try:
        layers = getattr(WALL_MODELS[case.wall.model](case), "total_layers", None)
    except Exception:  # a wall model that cannot say: derive it like the particle wall does
        layers = None
    if layers is None:
        k = case.kernel
        largest = max(k.radius_density, k.radius_gradient, k.radius_laplacian)
        layers = case.wall.layers or max(1, math.ceil(largest - 1e-9) - 1)
    return int(layers)


def _fluid_box(case: Case, blk) -> tuple:
    """A box holding every fluid point of a ``geometry.fluid`` entry (m): its own, the tank below a
    flood fill's level, the tank for the inside of a shape."""
    tank = list(case.geometry.tank)
    if blk.kind == "box":
        return blk.min, blk.max
    top = blk.level if blk.kind == "flood" else tank[-1]
    return [0.0] * len(tank), tank[:-1] + [top]


def _wall_box(case: Case, entry) -> tuple:
    """The bounding box of a ``geometry.walls`` entry (m; a slope: the tank)."""
    if entry.kind == "slope":
        return [0.0] * len(case.geometry.tank), list(case.geometry.tank)
    from emps.geometry.layers import wall_shape

    shape = wall_shape(case, entry)
    return list(shape.lo), list(shape.hi)


def estimate_memory(case: Case) -> MemoryEstimate:
    d = case.case.dim
    l0 = case.resolution.l0
    n_fluid = sum(math.prod(_cells(hi - lo, l0) for lo, hi in zip(*_fluid_box(case, b))) for b in case.geometry.fluid)
    n_in = [_cells(t, l0) for t in case.geometry.tank]
    layers = _wall_layers(case)
    box = math.prod(n + 2 * layers for n in n_in[:-1]) * (n_in[-1] + layers)
    n_wall = box - math.prod(n_in) if math.isfinite(box) else math.inf  # (inf - inf would be NaN)
    # obstacles: at most every cell of each box is a wall or dummy particle (geometry/obstacles.py)
    n_wall += sum(math.prod(_cells(hi - lo, l0) for lo, hi in zip(b.min, b.max)) for b in case.geometry.obstacles)
    # walls from geometry (geometry.layers): at most every node of each one's box and its layers
    n_wall += sum(math.prod(_cells(hi - lo + 2 * layers * l0, l0) for lo, hi in zip(*_wall_box(case, w)))
                  for w in case.geometry.walls)
    k = case.kernel
    r = max(k.radius_density, k.radius_gradient, k.radius_laplacian) + case.neighbours.skin
    ball = math.pi * r * r if d == 2 else 4.0 / 3.0 * math.pi * r**3
    m = NEIGHBOUR_MARGIN * ball
    n = n_fluid + n_wall
    every = 16 * d + 1 + 24 + 16 + 2 * (8 * d + 8) + 400 + 200
    fluid = 8 * d + 24 * d + 16
    listed = 16 + 2 * 4 * m
    run = n * every + n_fluid * fluid + n * listed
    setup = box * (72 + 32 * d) + n_fluid * 8 * d * 4
    return MemoryEstimate(n_fluid, n_wall, m, setup, run)


_SUFFIX = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12, "ki": 2**10, "mi": 2**20, "gi": 2**30, "ti": 2**40}


def parse_bytes(text: str) -> float:
    """``"8G"``, ``"512M"``, ``"1.5e9"``, ``"2GiB"`` -> bytes; ValueError if not a positive size."""
    mt = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]i?)?[bB]?\s*", text)
    if not mt:
        raise ValueError(f"not a size: {text!r} (examples: 8G, 512M, 2e9)")
    v = float(mt.group(1)) * _SUFFIX[(mt.group(2) or "").lower()]
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"not a positive size: {text!r}")
    return v


def _meminfo_available() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room() -> float | None:
    """Room left under a cgroup v2 ``memory.max`` of this process, if any."""
    try:
        rel = Path("/proc/self/cgroup").read_text().strip().split("\n")[0].split(":", 2)[2]
        base = Path("/sys/fs/cgroup") / rel.lstrip("/")
        limit = (base / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return float(limit) - float((base / "memory.current").read_text().strip())
    except (OSError, ValueError, IndexError):
        return None


def memory_limit(case: Case) -> tuple[float, str]:
    """(bytes, where the figure comes from)."""
    if case.limits.max_memory_gb is not None:
        return case.limits.max_memory_gb * 1e9, "limits.max_memory_gb"
    env = os.environ.get("EMPS_MAX_MEMORY")
    if env:
        try:
            return parse_bytes(env), "EMPS_MAX_MEMORY"
        except ValueError as e:
            raise CaseError(f"environment variable EMPS_MAX_MEMORY: {e}") from None
    avail, src = _meminfo_available(), "available memory (MemAvailable)"
    if avail is None:
        try:
            avail, src = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")), "free memory (sysconf)"
        except (ValueError, OSError, AttributeError):
            return math.inf, "unknown"
    room = _cgroup_room()
    if room is not None and room < avail:
        avail, src = room, "room under the cgroup memory.max"
    return avail, src


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB" if math.isfinite(b) else "unbounded"


def check_memory(case: Case) -> MemoryEstimate:
    """Refuse (CaseError) a case that would need more memory than the limit; returns the estimate."""
    est = estimate_memory(case)
    if not est.n_total < ASTRONOMICAL:  # (also NaN or inf: never printed as a count)
        raise CaseError(f"key 'resolution.l0': l0 = {case.resolution.l0:g} m is far too small for this geometry: it "
                        f"would need astronomically many particles (more than {ASTRONOMICAL:.0e}; emps can index "
                        f"{MAX_PARTICLES:,})")
    if est.n_total > MAX_PARTICLES:
        raise CaseError(f"key 'resolution.l0': the geometry at l0 = {case.resolution.l0:g} m needs about "
                        f"{est.n_total:.3g} particles, more than emps can index ({MAX_PARTICLES:,})")
    limit, src = memory_limit(case)
    if est.bytes > limit:
        raise CaseError(
            f"key 'resolution.l0': the case needs about {_gb(est.bytes)} of memory ({est.n_fluid:,.0f} fluid + "
            f"{est.n_wall:,.0f} wall particles, ~{est.neighbours:.0f} neighbours each) but the limit is {_gb(limit)} "
            f"({src}); use a coarser l0 or a smaller geometry, or set limits.max_memory_gb or EMPS_MAX_MEMORY")
    return est
