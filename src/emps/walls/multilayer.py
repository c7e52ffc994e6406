"""The multi-layer wall ("particles" model, the report's previous model).

Wall particles do not move and have zero velocity; they take part in the pressure gradient and
the viscous term. Their pressure is not computed from their own number density (they are fixed,
so they cannot compress like the fluid next to them) but, as in the report, "by summation of fluid
particles in their neighbourhoods": the kernel average of the surrounding fluid pressures with the
hydrostatic correction (``physics.carried.carried_average``). Dummy particles behind them only count in
the fluid's number density.

Layer counts are derived from the radii, never fixed: a fluid particle next to the wall (at l0/2
from the wall line) sees wall layers up to a distance just below ``re``, so the gradient and the
Laplacian need ``K_p = ceil(re_p / l0) - 1`` pressure-carrying layers and the number density
``K_n = ceil(re_n / l0) - 1`` layers in all. The first ``K_p`` layers are wall particles, the
rest (if ``K_n > K_p``) dummies. With ``re = 3.5 l0`` for all three: 3 wall layers, no dummies;
with the classic ``re_n = re_grad = 2.1 l0``, ``re_lap = 4 l0``: 3 wall layers; with
``re_n = 3.5 l0``, ``re_grad = re_lap = 2.1 l0``: 1 wall + 2 dummy layers.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
from numba import njit

from emps.geometry.lattice import layers_needed, tank_shell, total_layers
from emps.geometry.layers import shape_layers
from emps.geometry.obstacles import cell_depths, obstacle_boxes, remeshed_tank

__all__ = ["ParticleWall", "layers_needed", "obstacle_particles", "part_names", "tank_faces"]

#: the tank's faces as wall parts (``output.forces``, docs/method.md "Forces on wall parts"), by
#: dimension: (name, axis, side) with side -1 the face at 0 and +1 the face at the tank's size; the
#: top is open. The order is the tie-break of a corner particle's face: the floor first.
TANK_FACES = {
    2: (("tank.bottom", 1, -1), ("tank.left", 0, -1), ("tank.right", 0, 1)),
    3: (("tank.bottom", 2, -1), ("tank.left", 0, -1), ("tank.right", 0, 1),
        ("tank.front", 1, -1), ("tank.back", 1, 1)),
}


def part_names(dim: int, obstacles, walls) -> list[str]:
    """Names of the wall parts of a case, in part-index order: the tank's faces (``TANK_FACES``),
    the box obstacles (their ``name``, or ``obstacle.<k>``), the ``geometry.walls`` by name."""
    return ([name for name, _, _ in TANK_FACES[dim]]
            + [ob.name if getattr(ob, "name", None) else f"obstacle.{k}" for k, ob in enumerate(obstacles)]
            + [w.name for w in walls])


def tank_faces(pts: np.ndarray, size) -> np.ndarray:
    """Face index (into ``TANK_FACES[d]``) of each tank-shell point ``pts [m, d]`` (m), for the tank
    of inner size ``size`` (m): the face whose plane is nearest among those the point lies behind
    (an edge or corner particle behind several); ties go to the face listed first (the floor, then
    the left, right, front, back faces)."""
    d = pts.shape[1]
    best = np.full(len(pts), np.inf)
    face = np.full(len(pts), -1, np.int64)
    for k, (_, axis, side) in enumerate(TANK_FACES[d]):
        behind = -pts[:, axis] if side < 0 else pts[:, axis] - size[axis]
        take = (behind > 0) & (behind < best - 1e-9 * max(1.0, float(np.max(size))))
        best[take] = behind[take]
        face[take] = k
    assert (face >= 0).all(), "a tank-shell point behind no face"
    return face


# -- its terms: none, every layer is made of particles (emps.walls.hooks) ---------------------------
@njit(inline="always", cache=True)
def _no_density(D, i, X, wf, wi, wp):
    """No wall number density: the wall is all particles."""
    return 0.0


@njit(inline="always", cache=True)
def _no_laplacian(D, i, X, U, wf, wi, wp):
    """No wall Laplacian term."""
    return 0.0, 0.0, 0.0


@njit(inline="always", cache=True)
def _no_gradient(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    """No wall gradient term."""
    return 0.0, 0.0, 0.0


@njit(inline="always", cache=True)
def _no_collision(D, i, X, U, dist, restitution, wf, wi, wp):
    """No wall collision (the pair collisions see the wall particles)."""
    return 0.0, 0.0, 0.0, False


@njit(inline="always", cache=True)
def _no_constraint(D, i, X, U, slot, record, wf, wi, wp):
    """No constraint on the particle's position."""
    pass


class NoWallParams(NamedTuple):
    """The (empty) constants record of a wall without terms (one unused field: numba's parallel
    loops take no empty tuple)."""

    unused: float


NO_WALL_PARAMS = NoWallParams(0.0)

NO_TERMS = SimpleNamespace(density=_no_density, laplacian=_no_laplacian, gradient=_no_gradient,
                           collision=_no_collision, constrain=_no_constraint)


class ParticleWall:
    """Wall and dummy particles in layers on the tank and the obstacles; no per-particle terms."""

    name = "particles"
    code = 0
    terms = NO_TERMS
    wall_min = np.zeros(0)  #: (diagnostics of wall models with terms: none here)
    contacts = np.zeros(0, np.int64)

    def __init__(self, case):
        k = case.kernel
        self.total_layers = total_layers(case)
        self.wall_layers = min(layers_needed(max(k.radius_gradient, k.radius_laplacian)), self.total_layers)
        self.l0 = case.resolution.l0
        self.tank = case.geometry.tank
        self.case = case

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """(wall positions, dummy positions), each ``[m, d]`` in m: the tank's, then the obstacles'
        (``geometry.obstacles``: boxes filled to the same depths), then the walls from geometry
        (``geometry.layers``, in the order of ``geometry.walls``)."""
        pts, layer = tank_shell(self.tank, self.l0, self.total_layers)
        ow, od, opart, odpart = obstacle_particles(self.case, self.wall_layers, self.total_layers, parts=True)
        tw, td = pts[layer <= self.wall_layers], pts[layer > self.wall_layers]
        n_faces = len(TANK_FACES[self.case.case.dim])
        tank = remeshed_tank(self.tank, self.l0)
        #: wall part of each wall particle, in wall-particle order (``part_names``); wall particles
        #: keep their slots (only the fluid is re-sorted), so slot ``n_fluid + k`` is wall particle k
        self.part = np.concatenate([tank_faces(tw, tank), opart + n_faces])
        #: and of each dummy particle (slot ``n_fluid + n_wall + k``): a moving part moves its dummies too
        self.dummy_part = np.concatenate([tank_faces(td, tank) if len(td) else np.zeros(0, np.int64),
                                          odpart + n_faces])
        self.part_names = part_names(self.case.case.dim, self.case.geometry.obstacles, self.case.geometry.walls)
        return np.concatenate([tw, ow]), np.concatenate([td, od])

    def describe(self) -> dict:
        return {"model": self.name, "wall_layers": self.wall_layers,
                "dummy_layers": self.total_layers - self.wall_layers}


def obstacle_particles(case, wall_layers: int, total_layers: int, parts: bool = False):
    """Multi-layer wall particles of all obstacles (boxes, then ``geometry.walls``): (wall ``[m, d]``,
    dummy ``[k, d]``), m; with ``parts``, also the obstacle's index (boxes, then walls) of each wall
    particle ``[m]`` and of each dummy ``[k]``."""
    d = case.case.dim
    walls, dummies = [np.zeros((0, d))], [np.zeros((0, d))]
    owner, d_owner = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    boxes = [cell_depths(box) for box in obstacle_boxes(case)]
    for k, (pts, depth) in enumerate(boxes + [(pts, depth) for _, pts, depth in shape_layers(case, total_layers)]):
        walls.append(pts[depth <= wall_layers])
        dummies.append(pts[(depth > wall_layers) & (depth <= total_layers)])
        owner.append(np.full(len(walls[-1]), k, np.int64))
        d_owner.append(np.full(len(dummies[-1]), k, np.int64))
    if parts:
        return np.concatenate(walls), np.concatenate(dummies), np.concatenate(owner), np.concatenate(d_owner)
    return np.concatenate(walls), np.concatenate(dummies)
