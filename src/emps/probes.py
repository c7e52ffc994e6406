"""Probes: quantities sampled as the run goes, written to ``probes.csv``.

Pressure probe at a point X (Pa): a kernel-weighted average over the pressure-carrying particles
(fluid and wall) within ``re_grad`` of X, each pressure carried to X by the hydrostatic correction,

    p(X) = sum_j w_j (P_j - rho g . (x_j - X)) / sum_j w_j,   w_j = w(max(|x_j - X|, l0/2)),

where w is the E-MPS weight (eq 4) with radius ``re_grad``, its distance floored at l0/2 (the
collision distance's default) so that a particle sitting on the probe does not get an infinite
weight. The result is floored at 0 (a probe in air reads 0). The same formula serves a point
inside the fluid, on a wall line, or behind it (wall particles carry pressure in every wall model).
A probe given a ``normal`` n (a sensor on a wall face, n pointing into the fluid) counts only the
fluid particles with (x_j - X) . n > 0: it sees its own side of the face and not the wall
particles of a neighbouring face, whose pressure comes from water the sensor does not touch.

Front probe (m): the position of the surge front, measured from the inner face of the left wall
(x = 0): the rightmost fluid particle of the largest cluster of fluid particles, two particles
being linked when closer than 1.5 l0. Lone splash particles or detached drops do not count.

Level probe (m): the water level at a horizontal position X (a wave gauge): the height of the
highest particle of the main fluid body (the same largest cluster as the front probe's) whose
horizontal distance to X is below 0.75 l0 (a band one or two lattice columns wide, never empty
under standing water), plus l0/2 (the half spacing that particle stands for), so a block of N
layers on the floor reads N l0 exactly. Detached drops and spray do not count; a jet still joined
to the body does, also above an air pocket (as a gauge looking down at the first surface would see
it). 0 when no particle of the main body is in the band (dry).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .particles import FLUID, WALL


class PressureProbe:
    def __init__(self, name, point, radius, l0, rho, g, normal=None):
        self.name = name
        self.point = np.asarray(point, dtype=np.float64)
        self.normal = None if normal is None else np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
        self.radius = radius
        self.floor = 0.5 * l0
        self.rho = rho
        self.g = np.asarray(g, dtype=np.float64)

    def sample(self, particles, tree=None, carriers=None) -> float:
        x = particles.x
        idx = carriers[tree.query_ball_point(self.point, self.radius)] if tree is not None else None
        if idx is None:
            m = (particles.kind == FLUID) | (particles.kind == WALL)
            idx = np.nonzero(m)[0]
        if len(idx) == 0:
            return 0.0
        ids = getattr(particles, "ids", None)  # (frames read back from VTU files are in that order already)
        if ids is not None:
            idx = idx[np.argsort(ids[idx], kind="stable")]  # sum in the original order
        dx = x[idx] - self.point
        r = np.sqrt((dx**2).sum(axis=1))
        keep = r < self.radius
        if self.normal is not None:
            keep &= (particles.kind[idx] == FLUID) & (dx @ self.normal > 0.0)
        if not keep.any():
            return 0.0
        idx, dx, r = idx[keep], dx[keep], np.maximum(r[keep], self.floor)
        w = self.radius / r - 1.0
        p = particles.pressure[idx] - self.rho * (dx @ self.g)
        return max(0.0, float((w * p).sum() / w.sum()))


def main_body(xf: np.ndarray, link: float) -> np.ndarray:
    """Mask of the largest cluster of the points ``xf`` ``[n, d]``, two points being linked when
    closer than ``link``."""
    n = len(xf)
    pairs = cKDTree(xf).query_pairs(link, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    return labels == np.bincount(labels).argmax()


def _fluid(particles) -> np.ndarray:
    xf = particles.x[: particles.n_fluid][particles.kind[: particles.n_fluid] == FLUID]
    return xf[np.isfinite(xf).all(axis=1)]  # a run that blew up still gets its last probe row


class FrontProbe:
    def __init__(self, name, l0, axis=0):
        self.name = name
        self.link = 1.5 * l0
        self.axis = axis

    def sample(self, particles, tree=None, carriers=None, main=None) -> float:
        xf = _fluid(particles)
        if len(xf) == 0:
            return float("nan")
        if main is None:
            main = main_body(xf, self.link)
        return float(xf[main, self.axis].max())


class LevelProbe:
    def __init__(self, name, point, l0):
        self.name = name
        self.point = np.asarray(point, dtype=np.float64)  # horizontal position, d - 1 components
        self.l0 = l0
        self.link = 1.5 * l0  # as the front probe's
        self.band = 0.75 * l0

    def sample(self, particles, tree=None, carriers=None, main=None) -> float:
        xf = _fluid(particles)
        if len(xf) == 0:
            return 0.0
        if main is None:
            main = main_body(xf, self.link)
        return water_level(xf[main], self.point, self.l0, self.band)


def water_level(xf: np.ndarray, point: np.ndarray, l0: float, band: float) -> float:
    """Level (m) at horizontal ``point`` of the fluid body ``xf`` ``[n, d]`` (last axis vertical):
    the highest point within ``band`` horizontally, plus l0/2; 0 if none."""
    h = xf[:, :-1] - point
    y = xf[np.sqrt((h**2).sum(axis=1)) < band, -1]
    return float(y.max() + 0.5 * l0) if len(y) else 0.0


class ProbeSet:
    """All probes of a case; ``sample`` returns one row of values in probe order."""

    def __init__(self, case, re_grad_m):
        l0 = case.resolution.l0
        self.probes = []
        for p in case.probes:
            if p.kind == "pressure":
                self.probes.append(PressureProbe(p.name, p.point, re_grad_m, l0, case.fluid.density, case.fluid.gravity,
                                                 p.normal))
            elif p.kind == "level":
                self.probes.append(LevelProbe(p.name, p.point, l0))
            else:
                self.probes.append(FrontProbe(p.name, l0))
        self.names = [p.name for p in self.probes]

    def sample(self, particles) -> list[float]:
        carriers = np.nonzero(((particles.kind == FLUID) | (particles.kind == WALL))
                              & np.isfinite(particles.x).all(axis=1))[0]
        tree = cKDTree(particles.x[carriers]) if any(isinstance(p, PressureProbe) for p in self.probes) else None
        main = None  # the main fluid body, found once for all front and level probes
        shaped = [p for p in self.probes if isinstance(p, FrontProbe | LevelProbe)]
        if shaped:
            xf = _fluid(particles)
            if len(xf):
                main = main_body(xf, shaped[0].link)
        return [p.sample(particles, tree, carriers) if isinstance(p, PressureProbe) else p.sample(particles, main=main)
                for p in self.probes]
