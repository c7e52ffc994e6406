"""The multi-layer wall ("particles" model, the report's previous model).

Wall particles do not move, have zero velocity, compute their number density and pressure from
the same equation of state as the fluid, and take part in the pressure gradient and the viscous
term. Dummy particles behind them only count in the number density.

Layer counts are derived from the radii, never fixed: a fluid particle next to the wall (at l0/2
from the wall line) sees wall layers up to a distance just below ``re`` of the gradient and
Laplacian, so ``K_p = ceil(re_p / l0) - 1`` pressure-carrying layers are needed; the deepest of
them needs a full number-density neighbourhood behind it, which takes ``K_n = ceil(re_n / l0) - 1``
more (dummy) layers. With ``re = 3.5 l0`` for all three: 3 wall + 3 dummy layers.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import tank_shell


def layers_needed(radius: float) -> int:
    """Lattice layers within a radius given in l0 (strictly closer than it)."""
    return max(1, math.ceil(radius - 1e-9) - 1)


class ParticleWall:
    name = "particles"

    def __init__(self, case):
        k = case.kernel
        self.wall_layers = layers_needed(max(k.radius_gradient, k.radius_laplacian))
        self.total_layers = self.wall_layers + layers_needed(k.radius_density)
        if case.wall.layers is not None:
            self.total_layers = case.wall.layers
            self.wall_layers = min(self.wall_layers, self.total_layers)
        self.l0 = case.resolution.l0
        self.tank = case.geometry.tank

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """(wall positions, dummy positions), each ``[m, d]`` in m."""
        pts, layer = tank_shell(self.tank, self.l0, self.total_layers)
        return pts[layer <= self.wall_layers], pts[layer > self.wall_layers]

    def describe(self) -> dict:
        return {"model": self.name, "wall_layers": self.wall_layers, "dummy_layers": self.total_layers - self.wall_layers}
