"""Probes: quantities sampled as the run goes, written to ``probes.csv``.

Pressure probe at a point X (Pa): a kernel-weighted average over the pressure-carrying particles
(fluid and wall) within ``re_grad`` of X, each pressure carried to X by the hydrostatic correction,

    p(X) = sum_j w_j (P_j - rho g . (x_j - X)) / sum_j w_j,   w_j = w(max(|x_j - X|, l0/2)),

where w is the E-MPS weight (eq 4) with radius ``re_grad``, its distance floored at l0/2 (the
collision distance's default) so that a particle sitting on the probe does not get an infinite
weight. The result is floored at 0 (a probe in air reads 0). The same formula serves a point
inside the fluid, on a wall line, or behind it (wall particles carry pressure in every wall model).
A probe given a ``normal`` n (a sensor on a wall face, n pointing into the fluid) counts only the
fluid particles with (x_j - X) . n > 0: it sees its own side of the face and not the wall
particles of a neighbouring face, whose pressure comes from water the sensor does not touch.

A pressure probe with a ``diameter`` D (m) stands for a sensor of finite face, as an experiment's
transducer has: its reading is the mean of point readings over the face, a segment of length D
across ``normal`` in 2D (5 points, the midpoints of 5 equal parts) or a disc of diameter D
perpendicular to it in 3D (the points of a square grid of spacing D/5 inside the disc, 21
points), each point reading as above. For a pressure that varies linearly over the face the mean
is the centre's reading (the points are symmetric about it).

Front probe (m): the position of the surge front, measured from the inner face of the left wall
(x = 0): the rightmost fluid particle of the largest cluster of fluid particles, two particles
being linked when closer than 1.5 l0, carried on along the floor: from there, the fluid particles
near the floor (centres below 2 l0 above the tank floor) ahead of it are followed while each lies
within 4 l0 (along x) of the last one. Lone splash particles and drops in the air do not count;
the thin tip of the surge that breaks off the body but still slides on the floor does (it is the
front an experiment films), so the front does not jump back when the tip detaches.

Level probe (m): the water level at a horizontal position X (a wave gauge): the height of the
highest particle of the main fluid body (the same largest cluster as the front probe's) whose
horizontal distance to X is below 0.75 l0 (a band one or two lattice columns wide, never empty
under standing water), plus l0/2 (the half spacing that particle stands for), so a block of N
layers on the floor reads N l0 exactly. Detached drops and spray do not count; a jet still joined
to the body does, also above an air pocket (as a gauge looking down at the first surface would see
it). 0 when no particle of the main body is in the band (dry). A reading from the floor up (the
first surface from below, as a resistive gauge reads it: the column followed upwards while each
particle lies within 1.5-3.5 l0 of the one below) was tried against Lobovsky et al. (2014) on the
lobovsky case's VTU frames and kept out: it follows H2 as well or better, but reads H4 (near the
downstream wall, under the overturning return wave, where the 2D run traps more air than the
experiment) much too low (RMS of h/H 0.17-0.21 against 0.09 with this definition).

Run-up probe (m): the elevation above still water of the waterline on a plane beach (a ``slope``
of ``geometry.walls``, named by ``wall``), as the front probe reads a front on the floor, in the
slope's own frame: s along the slope's surface (rising), n the distance from its plane into the
water. Of the main body's particles within 2 l0 of the plane (n < 2 l0) and over the slope (s > 0,
up from its toe), the one farthest up is taken; from there the fluid particles within 2 l0 of the
plane further up are followed while each lies within 4 l0 (along s) of the last (a film that
breaks into beads still counts, spray above it does not). The waterline is l0/2 further up the
plane than that particle's foot on it (the half spacing the particle stands for), and the reading
its elevation minus the still-water ``level`` (default: the top of the initial fluid, its highest
particle plus l0/2). So a film of N particles lying on the slope reads its upper end exactly; at
rest the reading is a little below 0 (the lattice's wedge at the shoreline: its last particle
within 2 l0 of the plane lies l0/2 below the surface and up to 2 l0 off the plane), down to
-(1/2 + 2 cos a - 1/2 sin a) l0 on a slope of angle a. The run-up R is the largest reading.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from emps.neighbours.celllists import bin_static
from emps.particles import FLUID, WALL
from emps.physics.kernel import weight
from emps.physics.pairs import offset

# The probes are sampled from Python between calls of the compiled driver, up to 5000 times per
# simulated second (the Lobovsky case), so their sums and the cluster search are compiled too.


def face_points(point: np.ndarray, normal: np.ndarray, diameter: float) -> np.ndarray:
    """The sample points ``[m, d]`` (m) of a sensor face of ``diameter`` (m) centred on ``point``,
    perpendicular to the unit ``normal`` (module docstring); the point itself when D = 0."""
    d = len(point)
    if not diameter:
        return point.reshape(1, d)
    if d == 2:
        t = np.array([-normal[1], normal[0]])
        s = (np.arange(5) + 0.5) / 5 - 0.5
        return point + diameter * s[:, None] * t
    a = np.eye(3)[int(np.argmin(np.abs(normal)))]
    t1 = np.cross(normal, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    g = np.arange(-2, 3) / 5.0
    u, v = np.meshgrid(g, g, indexing="ij")
    inside = u**2 + v**2 <= 0.25 + 1e-12
    return point + diameter * (u[inside][:, None] * t1 + v[inside][:, None] * t2)


class PressureProbe:
    def __init__(self, name, point, radius, l0, rho, g, normal=None, diameter=None):
        self.name = name
        self.point = np.asarray(point, dtype=np.float64)
        self.normal = None if normal is None else np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
        self.diameter = diameter or 0.0  #: m, the sensor's face (0: a point)
        self.points = face_points(self.point, self.normal, self.diameter)  #: the face's sample points
        self.radius = radius
        self.floor = 0.5 * l0
        self.rho = rho
        self.g = np.asarray(g, dtype=np.float64)

    def sample(self, particles) -> float:
        return float(pressure_readings([self], particles)[0])


def pressure_readings(probes, particles, arrays=None) -> np.ndarray:
    """The readings of several ``PressureProbe`` of one radius, floor, density and gravity, in one
    pass over the particles (in the original particle order, over which the sums run);
    ``arrays``: their ``_probe_arrays``, made here unless given."""
    xt, order = _layout(particles)
    points, normals, use, owner = _probe_arrays(probes) if arrays is None else arrays
    p0 = probes[0]
    values = _pressure_probes(xt, particles.kind, particles.pressure, order, points, normals, use,
                              p0.radius, p0.floor, p0.rho, p0.g)
    return np.bincount(owner, values, len(probes)) / np.bincount(owner, minlength=len(probes))


def _probe_arrays(probes):
    """(sample points ``[k, d]``, their normals ``[k, d]`` (0 where none), has-a-normal ``[k]``,
    the probe each point belongs to ``[k]``): a point probe has one point, a sensor face several."""
    d = len(probes[0].point)
    points = np.concatenate([p.points for p in probes]).reshape(-1, d)
    owner = np.concatenate([np.full(len(p.points), k) for k, p in enumerate(probes)])
    normals = np.concatenate([np.tile(p.normal if p.normal is not None else np.zeros(d), (len(p.points), 1))
                              for p in probes]).reshape(-1, d)
    use = np.concatenate([np.full(len(p.points), p.normal is not None) for p in probes]).astype(np.bool_)
    return points, normals, use, owner


def _layout(particles):
    """(positions ``[d, n]`` C-contiguous, slots in the original order) of a ``Particles`` or of a
    frame read back from a VTU file (which is in that order already)."""
    xt = np.ascontiguousarray(particles.x.T)  # (for Particles, x.T is its own xt: no copy)
    if hasattr(particles, "slots_in_input_order"):
        return xt, particles.slots_in_input_order()
    return xt, np.arange(xt.shape[1])


@njit(cache=True)
def _pressure_probes(xt, kind, pressure, order, points, normals, use_normal, radius, floor, rho, g):
    """p(X) of the module docstring at each of ``points`` ``[k, d]``: sums over the carriers in
    ``order``; 0 where none is in range."""
    d = xt.shape[0]
    m = points.shape[0]
    sw = np.zeros(m)
    sp = np.zeros(m)
    r2max = radius * radius
    for s in range(order.shape[0]):
        j = order[s]
        k = kind[j]
        if k != FLUID and k != WALL:
            continue
        for q in range(m):
            if k == WALL and use_normal[q]:
                continue
            r2 = 0.0
            side = 0.0
            h = 0.0
            for a in range(d):
                dx = xt[a, j] - points[q, a]
                r2 += dx * dx
                side += dx * normals[q, a]
                h += dx * g[a]
            if not r2 < r2max or (use_normal[q] and not side > 0.0):  # (NaN positions fail too)
                continue
            w = weight(1.0 / max(math.sqrt(r2), floor), radius)  # distance floored at floor
            sw[q] += w
            sp[q] += w * (pressure[j] - rho * h)
    out = np.zeros(m)
    for q in range(m):
        if sw[q] != 0.0:
            out[q] = max(0.0, sp[q] / sw[q])
    return out


def main_body(xf: np.ndarray, link: float) -> np.ndarray:
    """Mask of the largest cluster of the points ``xf`` ``[n, d]``, two points being linked when
    closer than ``link``; of two clusters of the same size, the one holding the lower index."""
    return _main_body(np.ascontiguousarray(xf, dtype=np.float64), float(link))


@njit(inline="always", cache=True)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(cache=True)
def _main_body(xf, link):
    """Union-find over a grid of cells of size ``link``: the points are copied in cell order, and
    each is joined to the points of its own cell and of the 3^d - 1 cells around that are closer
    than ``link`` (each pair of cells visited once). The largest cluster wins; of two of the same
    size, the one holding the lower original index: the result does not depend on the order in
    which pairs are joined."""
    n, d = xf.shape  # d is 2 or 3
    mask = np.zeros(n, np.bool_)
    if n == 0:
        return mask
    xt = np.ascontiguousarray(xf.T)
    lo = np.empty(d)
    dims = np.empty(d, np.int64)
    for a in range(d):
        lo[a] = xt[a].min()
        dims[a] = int((xt[a].max() - lo[a]) / link) + 1
    n_cells = 1
    for a in range(d):
        n_cells *= dims[a]
    start, items = bin_static(xt, 0, n, lo, 1.0 / link, dims)  # items: sorted position -> original index
    xs = np.empty((d, n))  # positions in cell order, by axis: the pair loops read them in runs
    for q in range(n):
        for a in range(d):
            xs[a, q] = xt[a, items[q]]
    parent = np.arange(n)  # over sorted positions
    link2 = link * link
    ci = np.empty(d, np.int64)
    half = (3**d - 1) // 2  # stencil entry of the zero offset; those after it are the forward half
    for c in range(n_cells):
        if start[c] == start[c + 1]:
            continue
        rest = c
        for a in range(d):
            ci[a] = rest % dims[a]
            rest //= dims[a]
        for k in range(half, 3**d):
            c2 = 0
            stride = 1
            kk = k
            inside = True
            for a in range(d):
                b = ci[a] + kk % 3 - 1
                kk //= 3
                inside &= (b >= 0) & (b < dims[a])
                c2 += b * stride
                stride *= dims[a]
            if not inside:
                continue
            for p in range(start[c], start[c + 1]):
                x0, x1 = xs[0, p], xs[1, p]
                x2 = xs[2, p] if d > 2 else 0.0
                for q in range(p + 1 if c2 == c else start[c2], start[c2 + 1]):
                    r2 = offset(d, xs, q, x0, x1, x2)[3]
                    if r2 < link2:
                        rp = _root(parent, p)
                        rq = _root(parent, q)
                        if rp < rq:
                            parent[rq] = rp
                        elif rq < rp:
                            parent[rp] = rq
    size = np.zeros(n, np.int64)
    first = np.full(n, n, np.int64)  # lowest original index of each cluster (by root)
    for p in range(n):
        r = _root(parent, p)
        size[r] += 1
        first[r] = min(first[r], items[p])
    best = -1
    for r in range(n):
        if size[r] > 0 and (best < 0 or size[r] > size[best] or (size[r] == size[best] and first[r] < first[best])):
            best = r
    for p in range(n):
        mask[items[p]] = _root(parent, p) == best
    return mask


#: front probe: the floor band (centres below it, in l0) and the largest gap (in l0) followed along it
FRONT_FLOOR_BAND, FRONT_GAP = 2.0, 4.0


def _fluid(particles) -> np.ndarray:
    xf = particles.x[: particles.n_fluid][particles.kind[: particles.n_fluid] == FLUID]
    return xf[np.isfinite(xf).all(axis=1)]  # a run that blew up still gets its last probe row


def _body(xf, link) -> np.ndarray:
    """Positions ``[m, d]`` of the main fluid body of the fluid ``xf`` (empty without fluid)."""
    return xf[main_body(xf, link)] if len(xf) else xf


class FrontProbe:
    def __init__(self, name, l0, axis=0):
        self.name = name
        self.l0 = l0
        self.link = 1.5 * l0
        self.axis = axis

    def sample(self, particles, body=None, xf=None) -> float:
        """The front; ``xf`` (the fluid's positions) and ``body`` (the main body's) are found here
        unless given."""
        xf = _fluid(particles) if xf is None else xf
        body = _body(xf, self.link) if body is None else body
        return front_position(xf, body, self.l0, self.axis)


def front_position(xf: np.ndarray, body: np.ndarray, l0: float, axis: int = 0) -> float:
    """Front (module docstring) of the fluid ``xf`` ``[n, d]`` with main body ``body``; NaN without fluid."""
    if not len(body):
        return float("nan")
    return _carry_on(float(body[:, axis].max()), xf[xf[:, -1] < FRONT_FLOOR_BAND * l0, axis], l0)


def _carry_on(f: float, low: np.ndarray, l0: float) -> float:
    """``f`` carried on over the coordinates ``low`` ahead of it while each step is at most FRONT_GAP l0."""
    ahead = np.sort(low[low > f])
    if len(ahead):
        broken = np.nonzero(np.diff(ahead, prepend=f) > FRONT_GAP * l0 * (1 + 1e-12))[0]
        k = int(broken[0]) if len(broken) else len(ahead)
        f = float(ahead[k - 1]) if k else f
    return f


def slope_frame(normal: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(unit up-slope tangent ``t`` [2], unit normal ``n`` [2], the toe ``p`` [2]: the plane's point on
    the floor, z = 0) in the vertical plane of the slope's profile (x and the vertical axis), from
    the plane's upward unit ``normal`` and any ``point`` of it; ``ValueError`` for a level plane."""
    n = np.array([normal[0], normal[-1]], dtype=np.float64)
    t = np.array([n[1], -n[0]]) if n[0] < 0 else np.array([-n[1], n[0]])
    if not t[1] > 1e-12:
        raise ValueError("a runup probe needs a sloping plane (this one is level)")
    p = np.array([point[0], point[-1]], dtype=np.float64)
    return t, n, p - (p[1] / t[1]) * t


def runup_elevation(xf: np.ndarray, body: np.ndarray, l0: float, frame) -> float:
    """Elevation (m, above the tank floor) of the waterline on the slope of ``frame``
    (``slope_frame``) for the fluid ``xf`` ``[n, d]`` with main body ``body`` (module docstring);
    NaN when no particle of the body lies on the slope."""
    t, n, p = frame
    band = FRONT_FLOOR_BAND * l0

    def sn(x):
        r = np.column_stack([x[:, 0], x[:, -1]]) - p
        return r @ t, r @ n

    s_body, n_body = sn(body)
    on = (n_body < band) & (s_body > 0)
    if not on.any():
        return float("nan")
    s_all, n_all = sn(xf)
    s = _carry_on(float(s_body[on].max()), s_all[n_all < band], l0)
    return float(p[1] + (s + 0.5 * l0) * t[1])


class RunupProbe:
    def __init__(self, name, frame, l0, level):
        self.name = name
        self.frame = frame  #: slope_frame of the beach
        self.l0 = l0
        self.link = 1.5 * l0  # as the front probe's
        self.level = level  #: m, still water

    def sample(self, particles, body=None, xf=None) -> float:
        xf = _fluid(particles) if xf is None else xf
        body = _body(xf, self.link) if body is None else body
        return runup_elevation(xf, body, self.l0, self.frame) - self.level


class LevelProbe:
    def __init__(self, name, point, l0):
        self.name = name
        self.point = np.asarray(point, dtype=np.float64)  # horizontal position, d - 1 components
        self.l0 = l0
        self.link = 1.5 * l0  # as the front probe's
        self.band = 0.75 * l0

    def sample(self, particles, body=None, xf=None) -> float:
        """The level; ``body`` (the main body's positions) is found here unless given."""
        if body is None:
            body = _body(_fluid(particles) if xf is None else xf, self.link)
        return water_level(body, self.point, self.l0, self.band)


def water_level(xf: np.ndarray, point: np.ndarray, l0: float, band: float) -> float:
    """Level (m) at horizontal ``point`` of the fluid body ``xf`` ``[n, d]`` (last axis vertical):
    the highest point within ``band`` horizontally, plus l0/2; 0 if none."""
    h = xf[:, :-1] - point
    y = xf[np.sqrt((h**2).sum(axis=1)) < band, -1]
    return float(y.max() + 0.5 * l0) if len(y) else 0.0


class ProbeSet:
    """All probes of a case; ``sample`` returns one row of values in probe order."""

    def __init__(self, case, re_grad_m):
        l0 = case.resolution.l0
        self.probes = []
        for p in case.probes:
            if p.kind == "pressure":
                self.probes.append(PressureProbe(p.name, p.point, re_grad_m, l0, case.fluid.density, case.fluid.gravity,
                                                 p.normal, p.diameter))
            elif p.kind == "level":
                self.probes.append(LevelProbe(p.name, p.point, l0))
            elif p.kind == "runup":
                self.probes.append(RunupProbe(p.name, runup_frame(case, p.wall), l0,
                                              still_level(case) if p.level is None else p.level))
            else:
                self.probes.append(FrontProbe(p.name, l0))
        self.names = [p.name for p in self.probes]
        self.pressure = [p for p in self.probes if isinstance(p, PressureProbe)]
        self.shaped = [p for p in self.probes if not isinstance(p, PressureProbe)]
        self._arrays = _probe_arrays(self.pressure) if self.pressure else None

    def sample(self, particles) -> list[float]:
        readings = iter(pressure_readings(self.pressure, particles, self._arrays) if self.pressure else [])  # one pass
        xf = _fluid(particles) if self.shaped else None  # found once for all front and level probes
        body = _body(xf, self.shaped[0].link) if self.shaped else None
        return [float(next(readings)) if isinstance(p, PressureProbe) else p.sample(particles, body, xf)
                for p in self.probes]


def runup_frame(case, wall: str):
    """``slope_frame`` of the slope entry named ``wall`` of the case's geometry.walls."""
    from emps.geometry.slope import slope_plane

    entry = next(w for w in case.geometry.walls if w.name == wall and w.kind == "slope")
    return slope_frame(*slope_plane(entry, case.case.dim))


def still_level(case) -> float:
    """The still-water level (m) of a case: the top of its initial fluid, the highest fluid
    particle plus l0/2 (as a level probe reads a block)."""
    from emps.geometry.fluid import fluid_particles

    return float(fluid_particles(case)[:, -1].max() + 0.5 * case.resolution.l0)
