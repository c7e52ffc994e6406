"""Per-particle wall terms of the fast engine (``emps.engine``): the plug-in point of wall models.

The engine's pair passes sum over listed neighbours only. A wall model that represents (part of)
the wall by functions of the distance to the wall instead of particles (the one-layer wall,
eq 19-29) adds its per-particle terms here; each function is inlined into the pass that calls
it, after the sum over neighbours of fluid particle ``i``:

- ``density_term``   -> added to n_i (eq 5) at the predicted positions x** (pass ``density``);
- ``laplacian_term`` -> added to the *unscaled* Laplacian sum of i at x^k (pass ``predict``;
  the engine multiplies the sum by ``2d / (n0 lambda0)`` afterwards);
- ``collision_term`` -> velocity change of i by the wall at x* (pass ``density``), returned with
  a flag that is True when it is non-zero (the engine then moves i by dt times it, Jacobi-style,
  like the pair collisions);
- ``gradient_term``  -> added to the *unscaled* pressure-gradient sum of i at x** (pass
  ``correct``; the engine multiplies by ``d / n0``); an impermeability force can go here too,
  as an equivalent pressure-gradient contribution.

Arguments: ``code`` selects the wall model (``WALL_TERMS``; 0 = none, the multi-layer particle
wall, whose walls are all in the lists); ``D`` is the dimension (a compile-time constant in the
engine); ``X``, ``U`` ``[D, n]`` positions and velocities, ``P`` ``[n]`` pressures of the
current stage; ``wf`` (float64, 2-D) and ``wi`` (int64, 2-D) hold the model's data (segments,
tables, ...), built by the wall model's ``engine_data()`` and passed through unchanged. Vector
terms return three components (the third is ignored in 2D). The functions must only read, and
must not depend on the particle order (the engine re-sorts the fluid at list rebuilds).
"""

from __future__ import annotations

from numba import njit

WALL_TERMS = {"particles": 0}


@njit(inline="always", cache=True)
def density_term(code, D, i, X, wf, wi):
    return 0.0


@njit(inline="always", cache=True)
def laplacian_term(code, D, i, X, U, wf, wi):
    return 0.0, 0.0, 0.0


@njit(inline="always", cache=True)
def gradient_term(code, D, i, X, P, wf, wi):
    return 0.0, 0.0, 0.0


@njit(inline="always", cache=True)
def collision_term(code, D, i, X, U, dist, restitution, wf, wi):
    return 0.0, 0.0, 0.0, False
