"""Particle storage: one structure of arrays for all particles.

Particles are ordered fluid first (``0..n_fluid-1``), then pressure-carrying wall particles,
then dummy particles that only count in the number density. A fluid particle that leaves the
domain keeps its slot but its kind becomes ``OUT`` and every kernel skips it.
"""

from __future__ import annotations

import numpy as np

FLUID, WALL, DUMMY, OUT = 0, 1, 2, 3
KIND_NAMES = {FLUID: "fluid", WALL: "wall", DUMMY: "dummy", OUT: "out"}


class Particles:
    """All particle arrays (SI units). ``x``, ``u``: ``[n, d]``; the rest ``[n]``.

    Positions and velocities are stored as structure of arrays, ``xt``, ``ut`` ``[d, n]``
    (C-contiguous; what the compiled engine works on); ``x`` and ``u`` are ``[n, d]`` views of
    them (transposed, so not C-contiguous), and assigning to ``x`` or ``u`` copies into them.
    The fast engine re-sorts the fluid block by cell at list rebuilds: ``ids`` holds each slot's
    original index (0..n-1 in the order of ``from_blocks``), and outputs are written in that order."""

    def __init__(self, x, u, kind, n_fluid: int, n_wall: int, n_dummy: int):
        x = np.asarray(x, dtype=np.float64)
        self.xt = np.ascontiguousarray(x.T)  #: position, m, [d, n]
        self.ut = np.ascontiguousarray(np.asarray(u, dtype=np.float64).T)  #: velocity, m/s, [d, n]
        self.kind = np.asarray(kind, dtype=np.int8)  #: int8, FLUID / WALL / DUMMY / OUT
        self.n_fluid = int(n_fluid)
        self.n_wall = int(n_wall)
        self.n_dummy = int(n_dummy)
        n = x.shape[0]
        self.number_density = np.zeros(n)  #: n* of the last step (eq 5), dimensionless
        self.pressure = np.zeros(n)  #: Pa
        self.ids = np.arange(n, dtype=np.int64)  #: original index of the particle in each slot

    @property
    def x(self) -> np.ndarray:
        """Positions ``[n, d]`` (m), a view of ``xt``."""
        return self.xt.T

    @x.setter
    def x(self, value) -> None:
        self.xt[...] = np.asarray(value).T

    @property
    def u(self) -> np.ndarray:
        """Velocities ``[n, d]`` (m/s), a view of ``ut``."""
        return self.ut.T

    @u.setter
    def u(self, value) -> None:
        self.ut[...] = np.asarray(value).T

    def slots_in_input_order(self) -> np.ndarray:
        """Slot of each original particle index: ``arr[slots_in_input_order()]`` lists ``arr`` in
        the original order whatever re-sorting happened."""
        slots = np.empty(self.n_total, np.int64)
        slots[self.ids] = np.arange(self.n_total)
        return slots

    def in_input_order(self) -> Particles:
        """A copy with every array in the original particle order (for outputs)."""
        o = self.slots_in_input_order()
        q = Particles(self.x[o], self.u[o], self.kind[o], self.n_fluid, self.n_wall, self.n_dummy)
        q.number_density[:] = self.number_density[o]
        q.pressure[:] = self.pressure[o]
        return q

    @classmethod
    def from_blocks(cls, fluid: np.ndarray, wall: np.ndarray, dummy: np.ndarray) -> Particles:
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
