"""The fluid particles of a case: its fluid blocks on the tank's lattice, outside every obstacle."""

from __future__ import annotations

import numpy as np

from emps.errors import CaseError
from emps.geometry.lattice import block_particles, cells
from emps.geometry.obstacles import obstacle_boxes, outside_obstacles


def fluid_particles(case) -> np.ndarray:
    """Fluid lattice points of the case's blocks, on the tank's lattice, outside every obstacle.

    A block's ends are rounded to the nearest tank lattice lines (``round(min / l0)``,
    ``round(max / l0)``; a block starting at 0 fills ``cells(max, l0)`` cells as before) and
    clipped to the tank as re-meshed, so that fluid never overlaps the tank's wall particles
    when the tank's size is not a multiple of l0 (a column at the far end of the MARIN tank)."""
    l0 = case.resolution.l0
    n_tank = [cells(t, l0) for t in case.geometry.tank]
    blocks = []
    for b in case.geometry.fluid:
        i0 = [min(max(0, int(round(v / l0))), n - 1) for v, n in zip(b.min, n_tank)]
        i1 = [min(max(a + 1, int(round(v / l0))), n) for a, v, n in zip(i0, b.max, n_tank)]
        blocks.append(block_particles(np.asarray(i0) * l0, np.asarray(i1) * l0, l0))
    x = np.concatenate(blocks)
    x = x[outside_obstacles(x, obstacle_boxes(case), l0)]
    if len(x) == 0:
        raise CaseError("key 'geometry.fluid': every fluid particle lies inside an obstacle (geometry.obstacles)")
    # blocks that touch or overlap must not duplicate particles
    key = np.round(x / l0 * 2).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return x[np.sort(first)]
