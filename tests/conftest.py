from emps.cache import configure

configure()  # numba's cache folder before compiled code is imported (oracle, the tests; emps/cache.py)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from oracle import brute_force_pairs  # noqa: E402


def lattice(dim: int, half: int, l0: float = 1.0, jitter: float = 0.0, seed: int = 0):
    """A (2 half + 1)^dim lattice of spacing l0 centred on the origin (``[n, dim]``); index of the
    centre."""
    ax = np.arange(-half, half + 1) * l0
    g = np.meshgrid(*([ax] * dim), indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1).astype(np.float64)
    centre = int(np.argmin((x**2).sum(axis=1)))
    if jitter:
        x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * l0
    return np.ascontiguousarray(x), centre


class Lattice:
    """A lattice with its brute-force neighbour lists in the engine's flat form: the neighbours
    of i are ``nbr[off[i]:off[i + 1]]`` (int32, ascending: ``oracle.brute_force_pairs``), every
    j != i closer than the radius (times 1 + 1e-4, so that no lattice pair at exactly re is left to
    rounding: the operators mask r >= re themselves)."""

    def __init__(self, x, centre, radius):
        self.x = x  #: [n, d]
        self.X = np.ascontiguousarray(x.T)  #: [d, n], the row functions' layout
        self.c = centre
        lists = brute_force_pairs(x, radius * 1.0001)
        self.lists = [s.astype(np.int32) for s in lists]
        self.off = np.zeros(len(x) + 1, np.int64)
        self.off[1:] = np.cumsum([len(s) for s in self.lists])
        self.nbr = np.concatenate(self.lists).astype(np.int32)

    @property
    def n(self) -> int:
        return len(self.x)


@pytest.fixture
def make_lattice():
    def _make(dim, half, radius, l0=1.0, jitter=0.0):
        x, c = lattice(dim, half, l0, jitter)
        return Lattice(x, c, radius * l0)

    return _make
