"""Particle storage: one structure of arrays for all particles.

Particles are ordered fluid first (``0..n_fluid-1``), then pressure-carrying wall particles,
then dummy particles that only count in the number density. A fluid particle that leaves the
domain keeps its slot but its kind becomes ``OUT`` and every kernel skips it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLUID, WALL, DUMMY, OUT = 0, 1, 2, 3
KIND_NAMES = {FLUID: "fluid", WALL: "wall", DUMMY: "dummy", OUT: "out"}


@dataclass
class Particles:
    """All particle arrays (SI units). Shapes: ``x``, ``u``: ``[n, d]``; the rest ``[n]``."""

    x: np.ndarray  #: position, m
    u: np.ndarray  #: velocity, m/s
    kind: np.ndarray  #: int8, FLUID / WALL / DUMMY / OUT
    n_fluid: int
    n_wall: int
    n_dummy: int

    def __post_init__(self):
        n = self.x.shape[0]
        self.number_density = np.zeros(n)  #: n* of the last step (eq 5), dimensionless
        self.pressure = np.zeros(n)  #: Pa

    @classmethod
    def from_blocks(cls, fluid: np.ndarray, wall: np.ndarray, dummy: np.ndarray) -> "Particles":
        d = fluid.shape[1]
        x = np.concatenate([fluid, wall.reshape(-1, d), dummy.reshape(-1, d)]).astype(np.float64)
        kind = np.concatenate([
            np.full(len(fluid), FLUID, np.int8),
            np.full(len(wall), WALL, np.int8),
            np.full(len(dummy), DUMMY, np.int8),
        ])
        return cls(np.ascontiguousarray(x), np.zeros_like(x), kind, len(fluid), len(wall), len(dummy))

    @property
    def dim(self) -> int:
        return self.x.shape[1]

    @property
    def n_total(self) -> int:
        return self.x.shape[0]

    @property
    def n_list(self) -> int:
        """Particles that need a neighbour list: fluid and wall."""
        return self.n_fluid + self.n_wall

    @property
    def n_out(self) -> int:
        return int(np.count_nonzero(self.kind[: self.n_fluid] == OUT))
