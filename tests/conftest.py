import numpy as np
import pytest

from emps.neighbours.verlet import build_verlet
from emps.particles import FLUID


def lattice(dim: int, half: int, l0: float = 1.0, jitter: float = 0.0, seed: int = 0):
    """A (2 half + 1)^dim lattice of spacing l0 centred on the origin; index of the centre."""
    ax = np.arange(-half, half + 1) * l0
    g = np.meshgrid(*([ax] * dim), indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1).astype(np.float64)
    centre = int(np.argmin((x**2).sum(axis=1)))
    if jitter:
        x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * l0
    return np.ascontiguousarray(x), centre


@pytest.fixture
def make_lattice():
    def _make(dim, half, radius, l0=1.0, jitter=0.0):
        x, c = lattice(dim, half, l0, jitter)
        kind = np.full(len(x), FLUID, np.int8)
        off, nbr = build_verlet(x, kind, len(x), radius * l0 * 1.0001)
        return x, kind, off, nbr, c

    return _make
