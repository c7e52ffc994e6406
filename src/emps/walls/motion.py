"""Moving walls: prescribed rigid motions of named wall parts (``[[motion]]``; docs/method.md,
"Moving walls").

A part (a box obstacle or a ``geometry.walls`` entry, with its wall and dummy particles) moves
rigidly: at time t a particle laid at ``x0`` (where the case file puts the part) is at

    x(t) = c + s(t) + R(theta(t)) (x0 - c)

with ``s`` the translation, ``theta`` the rotation about the axis ``a`` through the hinge ``c``
(2D: about the axis out of the plane, counter-clockwise with x to the right and the vertical up).
Its velocity and acceleration are those of the rigid body,

    u = s' + theta' a x r,   a_w = s'' + theta'' a x r + theta'^2 a x (a x r),   r = R (x0 - c).

The laws (``motion_law``):

- ``piston``: s = (S/2) sin(2 pi tau / T) ramp(tau) along ``direction``, tau = t - start;
- ``flap``: theta = +-(angle/2) sin(2 pi tau / T) ramp(tau), the sign such that the part above
  the hinge leans along ``direction`` first;
- ``solitary``: Goring's (1978) piston path for a solitary wave of height H on depth d,
  dX/dt = c eta / (d + eta), eta = H sech^2(k (c (tau - T_G/2) - X)), k = sqrt(3 H / (4 d^3)),
  c = sqrt(g (d + H)), over T_G = 2 (3.8 + H/d) / (k c); then at rest (stroke ~ 2 H / (k d)); the
  ODE has a closed form in u = c (tau - T_G/2) - X: dX/du = eta / d (``goring_path``);
- ``file``: a CSV time series (t[, x, y, z][, angle]) through a cubic spline (velocity and
  acceleration are its derivatives); before its first and after its last time the part holds.

``ramp(tau) = (1 - cos(pi tau / T_r)) / 2`` for tau < T_r, then 1. Every law is sampled at
fixed times ``k h`` into a table (``motion_tables``: translation, angle, their first and second
derivatives), the step interpolates it linearly (``place_moving``); h is at most 1 ms and 1/1000 of
the period, so the interpolation error of the position is below 1e-6 of the stroke. The sample
times depend on the law only, not on the run's end: a resumed run with a later end reads the same
values.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit, prange

__all__ = ["KIND_KEYS", "Motion", "MovingWalls", "motion_law", "place_moving"]

#: the keys each kind needs and takes (the schema's check; ``axis`` is needed in 3D only)
KIND_KEYS = {
    "piston": ({"stroke", "period"}, {"stroke", "period", "ramp", "direction"}),
    "flap": ({"angle", "period", "hinge", "axis"}, {"angle", "period", "ramp", "direction", "hinge", "axis"}),
    "solitary": ({"height", "depth"}, {"height", "depth", "direction"}),
    "file": ({"file"}, {"file", "hinge", "axis"}),
}
H_MAX = 1e-3  #: s, the largest table step
PER_PERIOD = 1000  #: table steps per period (and per Goring duration) at least
N_COLS = 12  #: table columns: s (3), theta, s' (3), theta', s'' (3), theta''


class Motion(NamedTuple):
    """The moving walls as the compiled step reads them (``MovingWalls.engine``; empty arrays
    without ``[[motion]]``: ``NO_MOTION``)."""

    slot: np.ndarray  #: int64 ``[m]``: the moving particles' slots
    body: np.ndarray  #: int64 ``[m]``: the part (motion entry) of each
    ref: np.ndarray  #: m, positions at rest ``[3, m]``
    xref: np.ndarray  #: m, positions at the last list build ``[d, m]``
    tab: np.ndarray  #: the motion tables ``[parts, samples, N_COLS]``
    meta: np.ndarray  #: per part: table step h, rows, hinge (3), axis (3)
    acc: np.ndarray  #: m/s^2, the wall particles' accelerations ``[d, n_wall]`` (empty: walls at rest)


class Law(NamedTuple):
    """A motion law: ``sample(t)`` -> (s [n, 3], theta [n], s', theta', s'', theta'') at the
    absolute times ``t`` (s), with table step ``h`` (s), hinge and unit axis (3-vectors)."""

    sample: object
    h: float
    hinge: np.ndarray
    axis: np.ndarray


def _unit3(v, d) -> np.ndarray:
    a = np.zeros(3)
    a[:d] = v
    return a / np.linalg.norm(a)


def _ramped_sine(tau, amp, period, ramp):
    """``amp sin(w tau) ramp(tau)`` and its first two derivatives (0 for tau < 0)."""
    w = 2 * math.pi / period
    on = tau > 0
    tau = np.where(on, tau, 0.0)
    if ramp > 0:
        q = math.pi / ramp
        inside = tau < ramp
        r = np.where(inside, 0.5 * (1 - np.cos(q * tau)), 1.0)
        r1 = np.where(inside, 0.5 * q * np.sin(q * tau), 0.0)
        r2 = np.where(inside, 0.5 * q * q * np.cos(q * tau), 0.0)
    else:
        r, r1, r2 = np.ones_like(tau), np.zeros_like(tau), np.zeros_like(tau)
    sn, cs = np.sin(w * tau), np.cos(w * tau)
    f = amp * sn * r
    f1 = amp * (w * cs * r + sn * r1)
    f2 = amp * (-w * w * sn * r + 2 * w * cs * r1 + sn * r2)
    return f * on, f1 * on, f2 * on


def solitary_k(height: float, depth: float) -> float:
    """k = sqrt(3 H / (4 d^3)) (1/m) of the sech^2 profile."""
    return math.sqrt(3.0 * height / (4.0 * depth**3))


def solitary_celerity(height: float, depth: float, g: float = 9.81) -> float:
    """c = sqrt(g (d + H)) (m/s)."""
    return math.sqrt(g * (depth + height))


def goring_stroke(height: float, depth: float) -> float:
    """Total piston stroke S = 2H / (k d) = sqrt(16 H d / 3) (m)."""
    return 2.0 * height / (solitary_k(height, depth) * depth)


def goring_duration(height: float, depth: float, g: float = 9.81) -> float:
    """T = 2 (3.8 + H/d) / (k c) (s): the time over which the piston makes its stroke."""
    return 2.0 * (3.8 + height / depth) / (solitary_k(height, depth) * solitary_celerity(height, depth, g))


def goring_path(t, height: float, depth: float, g: float = 9.81, start: float = 0.0) -> np.ndarray:
    """Piston displacement X(t) (m) of Goring's solitary-wave generation, X = 0 until ``start``.

    With u = c (t - start - T/2) - X, dX/dt = c eta / (d + eta) gives dX/du = eta / d, so X = (H /
    (k d)) (tanh(k u) + tanh(k c T / 2)) exactly, and u solves u + (H / (k d)) tanh(k u) = c (t -
    start - T/2) - (H / (k d)) tanh(k c T / 2) (monotone: Newton's method)."""
    k, c = solitary_k(height, depth), solitary_celerity(height, depth, g)
    T = goring_duration(height, depth, g)
    a = height / (k * depth)
    b = math.tanh(k * c * T / 2.0)
    tau = np.asarray(t, float) - start
    rhs = c * (tau - T / 2.0) - a * b
    u = rhs.copy()
    for _ in range(60):
        th = np.tanh(k * u)
        du = (u + a * th - rhs) / (1.0 + a * k * (1.0 - th * th))
        u -= du
        if np.all(np.abs(du) <= 1e-14 * (1.0 + np.abs(u))):
            break
    return np.where(tau > 0, a * (np.tanh(k * u) + b), 0.0)


def goring(height: float, depth: float, g: float):
    """Goring's (1978) solitary-wave piston path as the table samples it: (X(tau), X', X'') as
    functions of tau (s, from the start of the motion; at rest after T_G), and T_G (s)."""
    H, d = height, depth
    k, c = solitary_k(H, d), solitary_celerity(H, d, g)
    T = goring_duration(H, d, g)

    def path(tau):
        tau = np.asarray(tau, dtype=float)
        tc = np.clip(tau, 0.0, T)
        X = goring_path(tc, H, d, g)
        e = H / np.cosh(k * (c * (tc - T / 2) - X)) ** 2
        v = c * e / (d + e)
        th = k * (c * (tc - T / 2) - X)
        e1 = -2 * e * np.tanh(th) * k * (c - v)  # d eta / d tau along the path
        a = c * d * e1 / (d + e) ** 2
        moving = (tau > 0) & (tau < T)
        return np.where(tau > 0, X, 0.0), v * moving, a * moving

    return path, T


def _read_series(path: str, d: int):
    """The columns of a motion CSV: t, and displacement (m) by axis and angle (degrees) if given."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"motion file '{path}' does not exist")
    try:
        data = np.genfromtxt(p, delimiter=",", names=True, dtype=float, encoding="utf-8")
    except (ValueError, OSError) as e:
        raise ValueError(f"motion file '{path}': cannot read it as a CSV with a header row ({e})") from None
    names = [n.lower() for n in (data.dtype.names or ())]
    axes = ("x", "z") if d == 2 else ("x", "y", "z")
    allowed = {"t", "angle", *axes}
    bad = [n for n in names if n not in allowed]
    if "t" not in names or bad or len(names) < 2:
        raise ValueError(f"motion file '{path}': the header must be t and any of {', '.join(axes)}, angle "
                         f"(got {', '.join(names) or 'nothing'})")
    data = np.atleast_1d(data)
    cols = {n: np.asarray(data[o], dtype=float) for n, o in zip(names, data.dtype.names)}
    t = cols["t"]
    if len(t) < 2:
        raise ValueError(f"motion file '{path}': needs at least two rows")
    if not all(np.isfinite(v).all() for v in cols.values()):
        raise ValueError(f"motion file '{path}': holds an empty or non-numeric value")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"motion file '{path}': the times t must increase from row to row")
    return t, [cols.get(a) for a in axes], cols.get("angle")


def motion_law(m, d: int, gravity) -> Law:
    """The ``Law`` of the ``[[motion]]`` entry ``m`` in dimension ``d`` (ValueError for a bad file)."""
    up = -_unit3(gravity, d) if any(gravity) else _unit3([0.0] * (d - 1) + [1.0], d)
    g = float(np.linalg.norm(gravity))
    direction = _unit3(m.direction if m.direction is not None else [1.0] + [0.0] * (d - 1), d)
    hinge = np.zeros(3)
    if m.hinge is not None:
        hinge[:d] = m.hinge
    axis = _unit3(m.axis, d) if m.axis is not None else np.array([0.0, 0.0, 1.0])

    def pack(t, s, s1, s2, th, th1, th2):
        n = len(t)
        s, s1, s2 = (np.zeros((n, 3)) if v is None else v for v in (s, s1, s2))
        th, th1, th2 = (np.zeros(n) if v is None else v for v in (th, th1, th2))
        return s, th, s1, th1, s2, th2

    if m.kind in ("piston", "flap"):
        ramp = m.period if m.ramp is None else m.ramp
        h = min(H_MAX, m.period / PER_PERIOD)
        if m.kind == "piston":
            def sample(t):
                f, f1, f2 = _ramped_sine(t - m.start, m.stroke / 2, m.period, ramp)
                return pack(t, f[:, None] * direction, f1[:, None] * direction, f2[:, None] * direction,
                            None, None, None)
        else:
            lean = float(np.dot(np.cross(axis, up), direction))
            if abs(lean) < 1e-9:
                raise ValueError("the flap's direction lies along its axis or the vertical: it sets which way "
                                 "the part above the hinge leans first")
            amp = math.copysign(math.radians(m.angle) / 2, lean)

            def sample(t):
                f, f1, f2 = _ramped_sine(t - m.start, amp, m.period, ramp)
                return pack(t, None, None, None, f, f1, f2)
        return Law(sample, h, hinge, axis)
    if m.kind == "solitary":
        if m.height >= 0.8 * m.depth:
            raise ValueError(f"a solitary wave of height {m.height} m on depth {m.depth} m breaks "
                             "(H/d must stay below about 0.78)")
        path, T = goring(m.height, m.depth, g)

        def sample(t):
            X, v, a = path(t - m.start)
            return pack(t, X[:, None] * direction, v[:, None] * direction, a[:, None] * direction, None, None, None)
        return Law(sample, min(H_MAX, T / PER_PERIOD), hinge, axis)
    from scipy.interpolate import CubicSpline

    t_file, comps, angle = _read_series(m.file, d)
    if angle is not None and m.hinge is None:
        raise ValueError(f"motion file '{m.file}' has an angle column: the motion needs hinge (the rotation axis' point)")
    if angle is None and (m.hinge is not None or m.axis is not None):
        raise ValueError(f"motion file '{m.file}' has no angle column: hinge and axis are not used")
    if d == 3 and angle is not None and m.axis is None:
        raise ValueError(f"motion file '{m.file}' has an angle column: a 3D motion needs axis")
    splines = [None if v is None else CubicSpline(t_file, v) for v in comps]
    spl_a = None if angle is None else CubicSpline(t_file, np.radians(angle))
    t0, t1 = float(t_file[0]), float(t_file[-1])

    def series(spl, t):
        tc = np.clip(t, t0, t1)
        inside = (t > t0) & (t < t1)
        return spl(tc), spl(tc, 1) * inside, spl(tc, 2) * inside

    def sample(t):
        s, s1, s2 = (np.zeros((len(t), 3)) for _ in range(3))
        for k, spl in enumerate(splines):
            if spl is not None:
                col = k if d == 3 else (0, 1)[k]
                s[:, col], s1[:, col], s2[:, col] = series(spl, t)
        th = th1 = th2 = None
        if spl_a is not None:
            th, th1, th2 = series(spl_a, t)
        return pack(t, s, s1, s2, th, th1, th2)
    h = min(H_MAX, float(np.min(np.diff(t_file))) / 2)
    h = max(h, (t1 - t0) / 2e5)  # (at most 200 000 samples over the file)
    return Law(sample, h, hinge, axis)


def motion_tables(laws: list[Law], t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(tab ``[n_bodies, rows, N_COLS]``, meta ``[n_bodies, 8]``: h, rows, hinge (3), axis (3)) of the
    laws, sampled at ``k h`` for ``k h`` up to past ``t_end`` (s)."""
    rows = [int(math.ceil(t_end / law.h)) + 3 for law in laws]
    tab = np.zeros((len(laws), max(rows, default=2), N_COLS))
    meta = np.zeros((len(laws), 8))
    for b, (law, n) in enumerate(zip(laws, rows)):
        t = np.arange(n) * law.h
        s, th, s1, th1, s2, th2 = law.sample(t)
        tab[b, :n] = np.column_stack([s, th, s1, th1, s2, th2])
        tab[b, n:] = tab[b, n - 1]
        meta[b] = [law.h, n, *law.hinge, *law.axis]
    return tab, meta


# -- compiled: the rigid placement of the moving particles ---------------------------------------
@njit(cache=True)
def body_states(tab, meta, t):
    """The table row of each body at time t (s), linearly interpolated: ``[n_bodies, N_COLS]``."""
    nb = tab.shape[0]
    out = np.empty((nb, N_COLS))
    for b in range(nb):
        h, n = meta[b, 0], int(meta[b, 1])
        s = t / h
        k = int(math.floor(s))
        if k < 0:
            k, f = 0, 0.0
        elif k >= n - 1:
            k, f = n - 2, 1.0
        else:
            f = s - k
        for c in range(N_COLS):
            out[b, c] = tab[b, k, c] + f * (tab[b, k + 1, c] - tab[b, k, c])
    return out


@njit(inline="always", cache=True)
def place_moving(D, X, U, mv, t, nf):
    """Put every moving particle where its part is at time t (s) (``_place_loop``); ``mv`` the
    ``Motion`` record."""
    return _place_loop(D, X, U, mv.slot, mv.body, mv.ref, mv.xref, mv.tab, mv.meta, mv.acc, t, nf)


@njit(parallel=True, cache=True)
def _place_loop(D, X, U, slot, body, ref, xref, tab, meta, acc, t, nf):
    """Put every moving particle where its part is at time t (s): position into ``X``, velocity
    into ``U``, the wall particles' accelerations into ``mv``'s acceleration array (rows of the wall
    slots ``nf..``, for their pressure); returns the largest squared move (m^2) of a moving particle
    since the last list build (``mv``'s reference positions)."""
    m = slot.shape[0]
    if m == 0:
        return 0.0
    st = body_states(tab, meta, t)
    dmax = 0.0
    for q in prange(m):
        b = body[q]
        c0, c1, c2 = meta[b, 2], meta[b, 3], meta[b, 4]
        a0, a1, a2 = meta[b, 5], meta[b, 6], meta[b, 7]
        th, om, al = st[b, 3], st[b, 7], st[b, 11]
        r0 = ref[0, q] - c0
        r1 = ref[1, q] - c1
        r2 = ref[2, q] - c2 if D > 2 else 0.0
        if th != 0.0 or om != 0.0 or al != 0.0:  # Rodrigues: r cos + (a x r) sin + a (a . r)(1 - cos)
            cs, sn = math.cos(th), math.sin(th)
            ar = a0 * r0 + a1 * r1 + a2 * r2
            x0_ = a1 * r2 - a2 * r1
            x1_ = a2 * r0 - a0 * r2
            x2_ = a0 * r1 - a1 * r0
            r0, r1, r2 = (r0 * cs + x0_ * sn + a0 * ar * (1 - cs), r1 * cs + x1_ * sn + a1 * ar * (1 - cs),
                          r2 * cs + x2_ * sn + a2 * ar * (1 - cs))
        w0 = a1 * r2 - a2 * r1  # a x r
        w1 = a2 * r0 - a0 * r2
        w2 = a0 * r1 - a1 * r0
        v0 = a1 * w2 - a2 * w1  # a x (a x r)
        v1 = a2 * w0 - a0 * w2
        v2 = a0 * w1 - a1 * w0
        pos = (c0 + st[b, 0] + r0, c1 + st[b, 1] + r1, c2 + st[b, 2] + r2)
        vel = (st[b, 4] + om * w0, st[b, 5] + om * w1, st[b, 6] + om * w2)
        ac = (st[b, 8] + al * w0 + om * om * v0, st[b, 9] + al * w1 + om * om * v1, st[b, 10] + al * w2 + om * om * v2)
        i = slot[q]
        disp = 0.0
        for k in range(D):
            X[k, i] = pos[k]
            U[k, i] = vel[k]
            dx = pos[k] - xref[k, q]
            disp += dx * dx
        if i - nf < acc.shape[1]:
            for k in range(D):
                acc[k, i - nf] = ac[k]
        dmax = max(dmax, disp)
    return dmax


@njit(inline="always", cache=True)
def copy_moving(X, U, X2, U2, mv):
    """The moving particles' positions and velocities from (X2, U2) into (X, U) (``mv``: ``Motion``)."""
    _copy_loop(X, U, X2, U2, mv.slot)


@njit(parallel=True, cache=True)
def _copy_loop(X, U, X2, U2, slot):
    for q in prange(slot.shape[0]):
        i = slot[q]
        for k in range(X.shape[0]):
            X[k, i] = X2[k, i]
            U[k, i] = U2[k, i]


@njit(cache=True)
def mark_moving_built(X, mv):
    """Remember the moving particles' positions at a list build (``mv``'s reference positions)."""
    slot, xref = mv.slot, mv.xref
    for q in range(slot.shape[0]):
        for k in range(X.shape[0]):
            xref[k, q] = X[k, slot[q]]


def NO_MOTION(d: int) -> Motion:
    """The ``Motion`` of a case without moving walls (empty arrays)."""
    return Motion(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((3, 0)), np.zeros((d, 0)),
                  np.zeros((0, 2, N_COLS)), np.zeros((0, 8)), np.zeros((d, 0)))


class MovingWalls:
    """The moving particles of a case: ``engine`` is the ``Motion`` record the compiled step reads;
    empty arrays without ``[[motion]]``."""

    def __init__(self, case, wall, n_fluid: int, n_wall: int, x_rest: np.ndarray):
        d = case.case.dim
        parts = list(getattr(wall, "part_names", []))
        slots, bodies = [], []
        laws = []
        for b, m in enumerate(case.motion):
            k = parts.index(m.part)
            own = np.concatenate([n_fluid + np.nonzero(wall.part == k)[0],
                                  n_fluid + n_wall + np.nonzero(wall.dummy_part == k)[0]])
            slots.append(own)
            bodies.append(np.full(len(own), b, np.int64))
            laws.append(motion_law(m, d, case.fluid.gravity))
        slot = np.concatenate(slots).astype(np.int64) if slots else np.zeros(0, np.int64)
        body = np.concatenate(bodies) if bodies else np.zeros(0, np.int64)
        ref = np.zeros((3, len(slot)))
        ref[:d] = x_rest[slot].T
        self.n = len(slot)
        self.parts = [m.part for m in case.motion]
        if not laws:
            self.engine = NO_MOTION(d)
            return
        tab, meta = motion_tables(laws, float(case.time.end))
        self.engine = Motion(slot, body, ref, np.zeros((d, len(slot))), tab, meta, np.zeros((d, n_wall)))

    def describe(self) -> list[dict]:
        """Each moving part with its particle count and the largest displacement of its table (m)."""
        if not self.n:
            return []
        body, tab = self.engine.body, self.engine.tab
        return [{"part": p, "particles": int(np.count_nonzero(body == b)),
                 "max_displacement_m": float(np.abs(tab[b, :, :3]).max()),
                 "max_angle_deg": float(np.degrees(np.abs(tab[b, :, 3]).max()))} for b, p in enumerate(self.parts)]
