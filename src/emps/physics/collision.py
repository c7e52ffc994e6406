"""Collision models (case section ``[collision]``): what happens to particles that come too close.

- ``fixed``: the report's treatment of particles closer than a fixed distance
  (``collision.distance`` l0), with restitution ``collision.restitution`` (``collision_row``,
  called by the density pass);
- ``dynamic``: the dynamic particle collision (DPC) of Jandaghian et al. (2021) with its
  background-pressure repulsion, within its range ``collision.range`` l0 (``dynamic_collision_row``,
  pass ``collide``); ``collision.background`` (lambda) and ``collision.background_min`` (Pa) set
  the background pressure.

``collision.restitution`` is also the restitution of the one-layer wall's impermeability
(``walls.one_layer``), whose distance d_min defaults to half the model's ``contact_distance``.

A model is a class (``emps.physics.model``): its section ``Config``, its constants in
``CollisionParams`` (``prm.collision_range``, ...), its registry entry
``@COLLISION_MODELS.register``; its row function lives here and is called from its pass
(``emps.stepper.passes``).

``D`` is the dimension as a compile-time constant; ``X``, ``U`` ``[D, n]`` positions (m) and
velocities (m/s), ``P`` ``[n]`` pressures (Pa); the neighbours ``nbr[a:b]``, fluid ones
``nbr[a:b_fluid]`` (``emps.neighbours``).
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal, NamedTuple

from numba import njit
from pydantic import Field

from emps.physics.kernel import weight
from emps.physics.model import Family, Model, Section
from emps.physics.pairs import offset

COLLISION_MODELS = Family("collision", default="fixed")
COLLISION_FIXED, COLLISION_DYNAMIC = 0, 1


class CollisionParams(NamedTuple):
    """The constants of a collision model in the step, by the names the step's ``StepParams`` has
    them under (``prm.collision_range``); a model leaves the other models' fields at 0."""

    collision_model: int = -1  #: the model's ``code``
    collision_distance: float = 0.0  #: m, fixed: the collision distance
    collision_restitution: float = 0.0  #: fixed: of the pairs; every model: of the one-layer wall's f_imp
    collision_range: float = 0.0  #: m, dynamic: the range (the paper's l0)
    collision_background: float = 0.0  #: dynamic: lambda of the background pressure
    collision_background_min: float = 0.0  #: Pa, dynamic: the floor of the background pressure


Restitution = Annotated[float, Field(ge=0, le=1)]


class CollisionModel(Model):
    """A collision model; its section has ``restitution`` and a property ``contact_distance``: in
    l0, how close the model lets two particles come (the one-layer wall's d_min is half of it by
    default)."""

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        self.l0 = ctx.l0


@COLLISION_MODELS.register
class FixedCollision(CollisionModel):
    """The report's collision: an approaching pair closer than ``distance`` l0 exchanges
    ``(1 + e)`` of its normal momentum (``collision_row``)."""

    name = "fixed"
    code = COLLISION_FIXED

    class Config(Section):
        model: Literal["fixed"] = "fixed"
        distance: Annotated[float, Field(gt=0, le=1)] = 0.5  #: in l0, the collision distance
        restitution: Restitution = 0.2

        @property
        def contact_distance(self) -> float:
            return self.distance

    def params(self):
        c = self.cfg
        return CollisionParams(collision_model=self.code, collision_distance=float(c.distance * self.l0),
                               collision_restitution=float(c.restitution))


@COLLISION_MODELS.register
class DynamicCollision(CollisionModel):
    """The dynamic particle collision (DPC, Jandaghian et al. 2021; ``dynamic_collision_row``)
    within ``range`` l0: p_b = chi min(max(lambda |P_i + P_j|, min), lambda P_max)."""

    name = "dynamic"
    code = COLLISION_DYNAMIC

    class Config(Section):
        model: Literal["dynamic"] = "dynamic"
        #: keys of older versions: ``collision.distance`` was the dynamic collision's range
        renamed: ClassVar[dict[str, str]] = {"distance": "range"}
        range: Annotated[float, Field(gt=0, le=1)] = 0.5  #: in l0, the range (the paper's l0)
        restitution: Restitution = 0.2  #: of the one-layer wall's impermeability
        background: Annotated[float, Field(ge=0, le=1)] = 0.01  #: lambda
        background_min: Annotated[float, Field(ge=0)] = 0.0  #: Pa, the floor of the background pressure

        @property
        def contact_distance(self) -> float:
            return self.range

    def params(self):
        c = self.cfg
        return CollisionParams(collision_model=self.code, collision_restitution=float(c.restitution),
                               collision_range=float(c.range * self.l0), collision_background=float(c.background),
                               collision_background_min=float(c.background_min))


@njit(inline="always", cache=True)
def collision_row(D, i, X, U, nbr, a, b_fluid, b, c2, e):
    """Velocity change (m/s) of i from its approaching neighbours in ``nbr[a:b]`` closer than the
    collision distance (``c2`` its square, m^2), restitution ``e``: equal masses, so half of the
    exchange of normal momentum with a fluid neighbour (``q < b_fluid``) and all of it against a
    fixed particle. Returns (du0, du1, du2, whether any pair collided)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    du0 = du1 = du2 = 0.0
    hit = False
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)
        if r2 >= c2 or r2 == 0.0:
            continue
        r = math.sqrt(r2)
        vn = (u0 - U[0, j]) * d0 + (u1 - U[1, j]) * d1
        if D > 2:
            vn += (u2 - U[2, j]) * d2
        vn /= r
        if vn > 0.0:
            share = 0.5 if q < b_fluid else 1.0
            f = (1.0 + e) * share * vn
            du0 -= f * d0 / r
            du1 -= f * d1 / r
            if D > 2:
                du2 -= f * d2 / r
            hit = True
    return du0, du1, du2, hit


@njit(inline="always", cache=True)
def dynamic_collision_row(D, i, X, U, P, nbr, a, b_fluid, b, dc, eta2, scale, lam, p_lo, p_hi):
    """Velocity change (m/s) of i by the dynamic particle collision (DPC, Jandaghian et al. 2021)
    from its neighbours ``nbr[a:b]`` closer than its range ``dc`` (m; the paper's l0), fluid ones
    ``q < b_fluid``:

    - an approaching pair (u_ij . x_ij < 0, x_ij = x_i - x_j): ``- k_ij s_ij (u_ij . x_ij) /
      (r^2 + eta^2) x_ij``, an inelastic collision along the line of centres, with
      ``k_ij = chi_ij`` for ``dc/2 <= r < dc`` and 1 closer, ``s_ij`` = 1/2 for a fluid neighbour
      (equal masses) and 1 for a fixed wall particle;
    - any other pair: ``scale p_b,ij / (r^2 + eta^2) x_ij``, a repulsion by the background
      pressure ``p_b,ij = chi_ij min(max(lam |P_i + P_j|, p_lo), p_hi)`` (Pa) with
      ``scale = dt / rho``;

    ``chi_ij = sqrt(w(r, dc) / w(dc/2, dc)) = sqrt(dc/r - 1)``: 0 at r = dc, 1 at dc/2. ``eta2``
    (m^2) regularises r -> 0. Returns (du0, du1, du2, whether any pair acted)."""
    x0, x1 = X[0, i], X[1, i]
    x2 = X[2, i] if D > 2 else 0.0
    u0, u1 = U[0, i], U[1, i]
    u2 = U[2, i] if D > 2 else 0.0
    pi = P[i]
    dc2 = dc * dc
    du0 = du1 = du2 = 0.0
    hit = False
    for q in range(a, b):
        j = nbr[q]
        d0, d1, d2, r2 = offset(D, X, j, x0, x1, x2)  # d = x_j - x_i = -x_ij
        if r2 >= dc2 or r2 == 0.0:
            continue
        r = math.sqrt(r2)
        chi = math.sqrt(weight(1.0 / r, dc))
        vn = (u0 - U[0, j]) * d0 + (u1 - U[1, j]) * d1
        if D > 2:
            vn += (u2 - U[2, j]) * d2
        # u_ij . x_ij = -vn
        den = 1.0 / (r2 + eta2)
        if vn > 0.0:  # approaching
            k = 1.0 if r < 0.5 * dc else chi
            share = 0.5 if q < b_fluid else 1.0
            f = k * share * vn * den  # du_i = f x_ij = -f d: away from j
            du0 -= f * d0
            du1 -= f * d1
            if D > 2:
                du2 -= f * d2
            hit = True
        else:
            pb = chi * min(max(lam * abs(pi + P[j]), p_lo), p_hi)
            if pb > 0.0:
                f = scale * pb * den
                du0 -= f * d0
                du1 -= f * d1
                if D > 2:
                    du2 -= f * d2
                hit = True
    return du0, du1, du2, hit
