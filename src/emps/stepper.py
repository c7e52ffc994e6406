"""The two-stage explicit step of E-MPS (eq 10-11) and the time-step control.

One step from ``t^k`` to ``t^{k+1}`` (``dt`` s):

1. predictor (eq 10, with viscosity): ``u* = u^k + dt (nu <lap u>^k + g)`` with the Laplacian at
   ``x^k``; ``x* = x^k + dt u*`` (eq 11);
2. too-close particles: collision treatment at ``x*`` (changes ``u*`` and ``x*``);
3. number density ``n*`` (eq 5) at ``x*`` and pressure ``P(n*)`` of the fluid; wall particles
   take the kernel average of the fluid pressures around them (``operators.wall_pressure``);
   with ``pressure.smoothing`` > 0 the fluid pressures are then blended with the kernel average
   of their neighbours' (``operators.smooth_pressure``);
4. corrector: ``u^{k+1} = u* - dt/rho <grad P>*``, ``x^{k+1} = x* + dt (u^{k+1} - u*)``.

The compiled ``predict`` and ``correct`` each make one call into numba; the Python side only
checks the neighbour list between them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .operators import (collision, laplacian, minimum_pressure, number_density, pressure_gradient, smooth_pressure,
                        wall_pressure)
from .particles import FLUID, OUT
from .pressure import pressure_kernel
from .walls.one_layer import ONE_LAYER, add_wall_gradient, impermeability, wall_density, wall_predict


@njit(parallel=True, cache=True)
def _advance_predictor(x, u, kind, lap, nu, g, dt, nf):
    d = x.shape[1]
    for i in prange(nf):
        if kind[i] != FLUID:
            continue
        for k in range(d):
            u[i, k] += dt * (nu * lap[i, k] + g[k])
            x[i, k] += dt * u[i, k]


@njit(parallel=True, cache=True)
def _apply_collision(x, u, u_new, kind, dt, nf):
    d = x.shape[1]
    for i in prange(nf):
        if kind[i] != FLUID:
            continue
        for k in range(d):
            x[i, k] += dt * (u_new[i, k] - u[i, k])
            u[i, k] = u_new[i, k]


@njit(parallel=True, cache=True)
def _advance_corrector(x, u, kind, grad, rho, dt, nf, speed):
    d = x.shape[1]
    for i in prange(nf):
        s = 0.0
        if kind[i] == FLUID:
            for k in range(d):
                du = -dt / rho * grad[i, k]
                u[i, k] += du
                x[i, k] += dt * du
                s += u[i, k] * u[i, k]
        speed[i] = math.sqrt(s)


@njit(cache=True)
def predict(x, u, kind, nbr_off, nbr, re_lap, lap_coef, lap_model, nu, g, dt, nf, lap, wall):
    laplacian(x, kind, u, nbr_off, nbr, re_lap, lap_coef, lap_model, nf, lap)
    if wall.code == ONE_LAYER:  # wall functions (walls/one_layer.py): eq 26
        wall_predict(x, u, kind, nf, wall, lap)
    _advance_predictor(x, u, kind, lap, nu, g, dt, nf)
    if wall.code == ONE_LAYER:  # f_imp
        impermeability(x, u, kind, nf, wall, False)


@njit(cache=True)
def correct(x, u, kind, nbr_off, nbr, dt, nf, n_list, rho,
            col_dist, restitution, re_n, re_grad, grad_coef, grad_model, p_code, p_prm, g, p_floor,
            n_star, p, pmin, grad, ubuf, speed, wall, smoothing, pbuf):
    collision(x, u, kind, nbr_off, nbr, col_dist, restitution, nf, ubuf)
    _apply_collision(x, u, ubuf, kind, dt, nf)
    number_density(x, kind, nbr_off, nbr, re_n, nf, n_star)
    if wall.code == ONE_LAYER:  # wall functions: eq 19-21 (and the sums the gradient uses)
        wall_density(x, kind, nf, wall, n_star)
    pressure_kernel(n_star, kind, p, nf, p_code, p_prm)
    wall_pressure(x, kind, p, nbr_off, nbr, re_grad, rho, g, p_floor, nf, n_list)
    if smoothing > 0.0:
        smooth_pressure(x, kind, p, nbr_off, nbr, re_grad, rho, g, p_floor, nf, smoothing, pbuf)
    if grad_model != 0:
        minimum_pressure(x, kind, p, nbr_off, nbr, re_grad, pmin)
    pressure_gradient(x, kind, p, pmin, nbr_off, nbr, re_grad, grad_coef, grad_model, nf, grad)
    if wall.code == ONE_LAYER:  # wall functions: eq 27-29
        add_wall_gradient(x, kind, p, pmin, nbr_off, nbr, g, grad_model, nf, wall, grad)
    _advance_corrector(x, u, kind, grad, rho, dt, nf, speed)
    if wall.code == ONE_LAYER:  # f_imp
        impermeability(x, u, kind, nf, wall, True)
    return speed.max() if nf > 0 else 0.0


@njit(cache=True)
def mark_out(x, kind, lo, hi, nf):
    """Fluid particles outside ``[lo, hi]`` (or with a non-finite position) become OUT.
    Returns their indices."""
    d = x.shape[1]
    found = []
    for i in range(nf):
        if kind[i] != FLUID:
            continue
        bad = False
        for k in range(d):
            v = x[i, k]
            if not (v >= lo[k] and v <= hi[k]):
                bad = True
        if bad:
            kind[i] = OUT
            found.append(i)
    return np.array(found, dtype=np.int64)


class TimeStep:
    """Adaptive step: ``dt = min(cfl l0 / (c + |u|max), k_visc l0^2 / nu, max_step)``, or fixed."""

    def __init__(self, case, sound_speed: float):
        t = case.time
        self.l0 = case.resolution.l0
        self.c = sound_speed
        self.cfl = t.cfl
        nu = case.fluid.viscosity
        self.visc_limit = t.viscous_number * self.l0**2 / nu if nu > 0 else math.inf
        self.max_step = t.max_step or math.inf
        self.fixed = t.fixed_step

    def __call__(self, umax: float) -> float:
        if self.fixed is not None:
            return self.fixed
        return min(self.cfl * self.l0 / (self.c + umax), self.visc_limit, self.max_step)

    def stable_limit(self, umax: float) -> float:
        return min(self.cfl * self.l0 / (self.c + umax), self.visc_limit)
