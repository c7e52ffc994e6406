"""The hydrostatic start: the pressure of a fluid at rest on its initial lattice (the initial
state of the ``continuity`` density model, ``emps.physics.density``)."""

from __future__ import annotations

import numpy as np


def hydrostatic_pressure(x: np.ndarray, g: np.ndarray, rho: float, l0: float) -> np.ndarray:
    """The hydrostatic pressure (Pa) of each fluid particle ``x`` ``[m, d]`` at rest: rho |g|
    times its depth below the top of its own lattice column (the highest fluid particle of the
    same column plus l0/2), the vertical being the axis of gravity's largest component. Columns
    are the lattice columns of the initial fluid (a fluid on a lattice of spacing l0); with no
    gravity, 0."""
    g = np.asarray(g, dtype=np.float64)
    gmag = float(np.sqrt((g**2).sum()))
    if gmag == 0.0 or len(x) == 0:
        return np.zeros(len(x))
    v = int(np.argmax(np.abs(g)))
    up = -np.sign(g[v])
    height = up * x[:, v]
    others = [k for k in range(x.shape[1]) if k != v]
    key = np.round(x[:, others] / l0).astype(np.int64)
    _, col = np.unique(key, axis=0, return_inverse=True)
    col = col.reshape(-1)
    top = np.full(col.max() + 1, -np.inf)
    np.maximum.at(top, col, height)
    return rho * gmag * (top[col] + 0.5 * l0 - height)
