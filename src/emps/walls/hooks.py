"""The per-particle terms of a wall model in the step, chosen at compile time.

The passes' pair sums run over listed neighbours only. A wall model that represents (part of)
the wall by functions of the distance to it instead of particles (the one-layer wall, eq 19-29)
adds per-particle terms; each pass calls the hook after the sum over the neighbours of fluid
particle ``i``:

- ``wall_density(W, D, i, X, wf, wi, wp)`` -> added to n_i (eq 5) at x* / x** (pass ``density``);
- ``wall_laplacian(W, D, i, X, U, wf, wi, wp)`` -> added to the *unscaled* Laplacian sum of i at x^k
  (pass ``predict``; the pass multiplies the sum by the Laplacian's coefficient afterwards);
- ``wall_collision(W, D, i, X, U, dist, restitution, wf, wi, wp)`` -> velocity change of i by the wall
  at x* and a flag that is True when it is non-zero (the pass then moves i by dt times it,
  Jacobi-style, like the pair collisions);
- ``wall_gradient(W, D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp)`` -> added to the
  *unscaled* pressure-gradient sum of i at x** (pass ``correct``; scaled by ``d / n0``); it gets
  i's list range of wall particles (``nbr[qa:qb]``), the neighbourhood minimum ``pmin`` and the
  gradient model;
- ``wall_constrain(W, D, i, X, U, slot, record, wf, wi, wp)`` -> a constraint on i's own position and
  velocity right after the position update of the predictor (x*, ``record`` False) and of the
  corrector (x^{k+1}, ``record`` True: diagnostics go to the slot ``slot``, the particle's
  original index). It writes only column ``i`` of ``X``, ``U`` and i's own diagnostics slot.

``W`` is the wall model's ``code`` (``WALL_TERMS``), a numba literal: the hook resolves at compile
time to the model's own function (``terms`` of the model class, e.g. ``walls.one_layer.terms``),
so a case compiles only the terms of its wall model. ``wf`` (float64, 2-D) and ``wi`` (int64,
2-D) hold the model's tables and geometry, ``wp`` its constants (a named tuple, read by name),
built by its ``engine_data()`` and passed through unchanged. Vector
terms return three components (the third is ignored in 2D). Apart from ``constrain`` the terms
only read, and none depends on the particle order (the fluid is re-sorted at list rebuilds).

Adding a wall model: one module with the model class (``build``, ``total_layers``, ``describe``,
``code``, ``terms``: a namespace with the five functions above without ``W``) and one line in
``emps.walls.WALL_MODELS``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload


class TermData(NamedTuple):
    """A wall model's data as the step carries it (``engine_data()``): the hooks' ``wf``, ``wi``,
    ``wp``. A model without terms gets small zero arrays and an empty record (``no_term_data``).
    (``p`` is a tuple in a tuple: the passes hand ``wp`` to their parallel loops by itself, as numba's
    parallel loops take no nested tuple: numba issues 4846, 10139.)"""

    f: np.ndarray  #: float64 2-D: tables, geometry
    i: np.ndarray  #: int64 2-D
    p: tuple  #: the model's constants (a named tuple of numbers)


def no_term_data(params) -> TermData:
    """The ``TermData`` of a wall model without terms (its hooks read nothing)."""
    return TermData(np.zeros((8, 8)), np.zeros((2, 32), np.int64), params)

from emps.walls import WALL_TERMS


def _terms(W):
    """The terms namespace of the literal wall code ``W`` (None until numba offers the literal)."""
    if not isinstance(W, types.IntegerLiteral):
        return None
    return WALL_TERMS[W.literal_value]


def wall_density(W, D, i, X, wf, wi, wp):
    """Number density of the wall that is not made of particles, at particle i (dimensionless)."""
    raise NotImplementedError("compiled code only")


def wall_laplacian(W, D, i, X, U, wf, wi, wp):
    """Unscaled Laplacian term of the wall at particle i (three components)."""
    raise NotImplementedError("compiled code only")


def wall_gradient(W, D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    """Unscaled pressure-gradient term of the wall at particle i (three components)."""
    raise NotImplementedError("compiled code only")


def wall_collision(W, D, i, X, U, dist, restitution, wf, wi, wp):
    """Velocity change of particle i by the wall (three components, flag)."""
    raise NotImplementedError("compiled code only")


def wall_constrain(W, D, i, X, U, slot, record, wf, wi, wp):
    """Constraint on particle i's own position and velocity."""
    raise NotImplementedError("compiled code only")


@overload(wall_density, inline="always", prefer_literal=True)
def _density(W, D, i, X, wf, wi, wp):
    """Typing of ``wall_density``: the terms of wall code W."""
    t = _terms(W)
    if t is None:
        return None
    f = t.density

    def impl(W, D, i, X, wf, wi, wp):
        return f(D, i, X, wf, wi, wp)
    return impl


@overload(wall_laplacian, inline="always", prefer_literal=True)
def _laplacian(W, D, i, X, U, wf, wi, wp):
    """Typing of ``wall_laplacian``: the terms of wall code W."""
    t = _terms(W)
    if t is None:
        return None
    f = t.laplacian

    def impl(W, D, i, X, U, wf, wi, wp):
        return f(D, i, X, U, wf, wi, wp)
    return impl


@overload(wall_gradient, inline="always", prefer_literal=True)
def _gradient(W, D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
    """Typing of ``wall_gradient``: the terms of wall code W."""
    t = _terms(W)
    if t is None:
        return None
    f = t.gradient

    def impl(W, D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp):
        return f(D, i, X, P, pmin, grad_model, nbr, qa, qb, wf, wi, wp)
    return impl


@overload(wall_collision, inline="always", prefer_literal=True)
def _collision(W, D, i, X, U, dist, restitution, wf, wi, wp):
    """Typing of ``wall_collision``: the terms of wall code W."""
    t = _terms(W)
    if t is None:
        return None
    f = t.collision

    def impl(W, D, i, X, U, dist, restitution, wf, wi, wp):
        return f(D, i, X, U, dist, restitution, wf, wi, wp)
    return impl


@overload(wall_constrain, inline="always", prefer_literal=True)
def _constrain(W, D, i, X, U, slot, record, wf, wi, wp):
    """Typing of ``wall_constrain``: the terms of wall code W."""
    t = _terms(W)
    if t is None:
        return None
    f = t.constrain

    def impl(W, D, i, X, U, slot, record, wf, wi, wp):
        f(D, i, X, U, slot, record, wf, wi, wp)
    return impl
