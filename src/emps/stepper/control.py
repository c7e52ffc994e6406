"""The step's control, once: the time-step rule, when the lists are rebuilt, how a step ends.

Small inlined functions on the clock (``emps.stepper.state.CLOCK``, one record ``c``), called by
the CPU driver (``emps.stepper.driver.advance``) and, as CUDA device functions made from this
same source (``emps.gpu.shared.device``), by the GPU's control kernels (``emps.gpu.kernels``):
both targets take the same decisions with the same arithmetic.

A step: ``begin_step`` (dt, clamped to land on t_stop) -> predictor -> ``after_predict`` (an early
rebuild at x* when a particle moved more than skin/2 since the last build) -> density and
collisions -> ``after_collisions`` (which rows to recompute, an early rebuild at x**) -> walls,
corrector -> ``end_step`` (the clock; unstable, particles out) -> ``too_far`` (an early rebuild at
x^{k+1}); a scheduled rebuild is due at the next start when ``rebuild_due``.
"""

from __future__ import annotations

import math

from numba import njit

#: reasons the driver returns to Python (``REASONS``); ``NEXT``: go on with the next step
STOP, REBUILD, LEFT_DOMAIN, UNSTABLE, PAUSE = 0, 1, 2, 3, 4
NEXT = -1
REASONS = {STOP: "stop", REBUILD: "rebuild", LEFT_DOMAIN: "left-domain", UNSTABLE: "unstable", PAUSE: "pause"}

KW = dict(inline="always", cache=True)


@njit(**KW)
def time_step(prm, umax):
    """The time-step rule (s): ``min(cfl l0 / (c + |u|max), viscous_number l0^2 / nu, max_step)``,
    or the fixed step; ``umax`` the largest fluid speed of the last step (m/s)."""
    if prm.fixed_step > 0.0:
        return prm.fixed_step
    return min(prm.cfl_l0 / (prm.sound_speed + umax), prm.visc_limit, prm.max_step)


@njit(**KW)
def rebuild_due(prm, c):
    """True when the scheduled list rebuild is due (every ``neighbours.interval`` steps)."""
    return c["since"] >= prm.interval


@njit(**KW)
def too_far(prm, dmax):
    """True when a particle moved more than skin/2 since the last build (``dmax``: m^2)."""
    return dmax > prm.half_skin * prm.half_skin


@njit(**KW)
def begin_step(prm, c, t_stop, dt_given):
    """The step's dt into the clock (``dt_given > 0`` forces it; otherwise ``time_step``), shortened
    to land on ``t_stop`` when it reaches it (``clamped``); returns dt (s)."""
    t = c["t"]
    dt = dt_given if dt_given > 0.0 else time_step(prm, c["umax"])
    clamped = t + dt >= t_stop * (1 - 1e-12)
    if clamped:
        dt = t_stop - t
    c["dt"] = dt
    c["clamped"] = 1 if clamped else 0
    return dt


@njit(**KW)
def after_predict(prm, c, dmax):
    """After the predictor (``dmax`` the largest squared move of x*): True if the lists must be
    rebuilt at x* first."""
    c["phase"] = 1
    return too_far(prm, dmax)


@njit(**KW)
def after_collisions(prm, c, n_moved, dmax):
    """After the collisions moved ``n_moved`` particles (``dmax`` the largest squared move of those):
    the density of the rows around them is recomputed next (phase 2), or nothing (phase 3);
    True if the lists must be rebuilt at x** first (then every row is recomputed: ``full``)."""
    c["n_moved"] = n_moved
    c["phase"] = 3
    if n_moved > 0:
        c["phase"] = 2
        if too_far(prm, dmax):
            c["full"] = 1
            return True
    return False


@njit(**KW)
def end_step(prm, c, t_stop, vmax, bad, dmax, out):
    """The clock at the end of a step (``vmax`` the largest speed, ``bad`` the non-finite ones,
    ``dmax`` the largest squared move since the last build, ``out`` the particles that left the
    domain); returns ``UNSTABLE``, ``LEFT_DOMAIN`` or ``NEXT``. The smallest step leaves out the
    step shortened to land on ``t_stop``."""
    umax = vmax if bad == 0 else math.nan
    c["umax"] = umax
    dt = c["dt"]
    if c["clamped"]:
        c["t"] = t_stop
    else:
        c["t"] += dt
        c["dt_min"] = min(c["dt_min"], dt)
    c["steps"] += 1
    c["since"] += 1
    c["dt_max"] = max(c["dt_max"], dt)
    c["disp"] = dmax
    c["phase"] = 0
    c["full"] = 0
    c["n_out"] = out
    if not (umax <= prm.max_velocity):
        return UNSTABLE
    if out > 0:
        return LEFT_DOMAIN
    return NEXT
