"""The state of a run's step, by name: the records every pass, the driver, the GPU kernels and the
checkpoints read.

- ``Fields``: the per-particle arrays (positions and velocities and their second buffer, number
  density, pressure, ...), named tuple of arrays;
- ``Work``: the driver's index scratch (particles moved by a collision, the rows to recompute);
- ``Lists``: the padded neighbour lists (``nbr[i * stride + m]``, segment ends ``cnt``);
- ``Grid``: the cell grid the lists are built on, with its bins and the sort's scratch;
- the clock: one record (a numpy structured array of one element, ``CLOCK``): time, time step,
  counters, the stage of the step (``phase``);
- ``Request``: what one call of the driver is asked to do (stop time, step count, a forced dt);
- the moving walls (``emps.walls.motion.Motion``) and the wall model's data
  (``emps.walls.hooks.TermData``) have records of their own beside their code.

A record of arrays is a named tuple: numba passes it by value (its arrays by reference), and
numba-cuda takes named tuples of device arrays as kernel arguments. **One rule**: in compiled code,
take an array out of a record into a local name before indexing it (``X, U = f.x, f.u``;
``X[k, i] = ...``), never ``f.x[k, i] = ...``: a parallel loop loses the writes made through a
record's attribute (numba issues 5872, 7135, 10338, open in numba 0.68). ``tests/test_architecture.py``
checks the passes for that pattern.

The clock's fields are read as ``c = clock[0]; c["t"]`` (numba's record access on CPU and CUDA, and
numpy's in the CUDA simulator). Checkpoints store it as the two arrays of the older layout
(``clock_arrays``: the float fields, then the int fields, in the order of ``CLOCK``), so a
checkpoint of an earlier emps resumes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class Fields(NamedTuple):
    """The per-particle arrays of a step (n particles: fluid ``< nf``, then wall, then dummy)."""

    x: np.ndarray  #: m, positions ``[d, n]`` (x^k; the particles' own array)
    u: np.ndarray  #: m/s, velocities ``[d, n]``
    x2: np.ndarray  #: m, the second buffer of positions ``[d, n]`` (x*, x**)
    u2: np.ndarray  #: m/s, the second buffer of velocities ``[d, n]``
    xref: np.ndarray  #: m, fluid positions at the last list build ``[d, nf]``
    kind: np.ndarray  #: int8 ``[n]`` (``emps.particles``: fluid, wall, dummy, out)
    n: np.ndarray  #: number density ``[n]``
    p: np.ndarray  #: Pa, pressure ``[n]``
    pmin: np.ndarray  #: Pa, neighbourhood minimum of P ``[n]`` (``min``, ``cmps`` gradients)
    ps: np.ndarray  #: Pa, smoothed pressures ``[nf]`` (``pressure.smoothing``)
    du: np.ndarray  #: ``[d + 1, nf]``: collision velocity changes (rows :d), continuity's dn/dt (row d)
    moved: np.ndarray  #: int8 ``[nf]``: 1 if a collision moves the particle this step
    outflag: np.ndarray  #: int8 ``[nf]``: 1 if the particle left the domain this step
    ids: np.ndarray  #: int64 ``[n]``: each slot's original particle index


@njit(inline="always", cache=True)
def swapped(f: Fields) -> Fields:
    """The same fields with the two buffers exchanged (the second buffer read as the first);
    compiled code (Python: ``f._replace(x=f.x2, u=f.u2, x2=f.x, u2=f.u)``)."""
    return Fields(f.x2, f.u2, f.x, f.u, f.xref, f.kind, f.n, f.p, f.pmin, f.ps, f.du, f.moved, f.outflag, f.ids)


class Work(NamedTuple):
    """The driver's scratch (``[nf]`` each)."""

    mlist: np.ndarray  #: int64: the particles a collision moved
    aff: np.ndarray  #: int8: marks while collecting the affected rows
    alist: np.ndarray  #: int64: the rows whose density is recomputed


class Lists(NamedTuple):
    """Padded neighbour lists: row i is ``nbr[i * stride : i * stride + cnt[2, i]]``, fluid
    neighbours first (``cnt[0, i]``), then wall (to ``cnt[1, i]``), then dummy (to ``cnt[2, i]``)."""

    nbr: np.ndarray  #: int32 ``[n_list * stride]``
    cnt: np.ndarray  #: int32 ``[3, n_list]``
    stride: int


class Grid(NamedTuple):
    """The cell grid, its bins of wall and dummy particles, and the sort's scratch."""

    lo: np.ndarray  #: m, the grid's lower corner ``[d]``
    dims: np.ndarray  #: int64, cells per axis ``[d]``
    inv_h: float  #: 1/m, the inverse cell size
    reach: int  #: cells each way of a neighbourhood block
    r_list: float  #: m, the list radius (the largest re plus the skin)
    f_start: np.ndarray  #: int64 ``[n_cells + 1]``: fluid slots by cell (after the sort)
    w_start: np.ndarray  #: int64: wall particles by cell (offsets into ``w_items``)
    w_items: np.ndarray
    d_start: np.ndarray  #: int64: dummy particles by cell
    d_items: np.ndarray
    order: np.ndarray  #: int64 ``[nf]``: the sort's permutation
    cells: np.ndarray  #: int64 ``[nf]``: each fluid slot's cell
    tmp_f: np.ndarray  #: float scratch ``[nf]``
    tmp_i: np.ndarray  #: int64 scratch ``[nf]``
    tmp_b: np.ndarray  #: int8 scratch ``[nf]``


class StepState(NamedTuple):
    """Everything the driver works on besides the constants (``StepParams``), by name."""

    fields: Fields
    work: Work
    lists: Lists
    grid: Grid
    clock: np.ndarray  #: the clock (``CLOCK``, one record)
    terms: tuple  #: the wall model's term data (``emps.walls.hooks.TermData``)
    motion: tuple  #: the moving walls (``emps.walls.motion.Motion``)


class Request(NamedTuple):
    """One call of the driver: run until ``t_stop`` (s; the step that reaches it is shortened to
    land on it), at most ``max_steps`` steps; ``dt_given > 0`` forces that time step;
    ``max_phases > 0`` pauses after that many stages (tests)."""

    t_stop: float
    max_steps: int
    dt_given: float
    max_phases: int


#: the clock: float fields, then int fields (the checkpoints' two arrays, in this order)
CLOCK_FLOATS = (
    "t",  # s, the time
    "dt",  # s, the time step of the current step
    "umax",  # m/s, the largest fluid speed of the last step
    "dt_min",  # s, the smallest time step (steps shortened to land on t_stop left out)
    "dt_max",  # s, the largest time step
    "disp",  # m^2, the largest squared move since the last list build, at the last step's end
)
CLOCK_INTS = (
    "steps",  # steps done
    "since",  # steps since the last list build
    "phase",  # the stage the step is at (0 start, 1 after the predictor, 2 collisions, 3 correction)
    "n_act",  # active fluid particles (slots < n_act; the OUT ones after them)
    "full",  # 1: recompute every row's density after the collisions (a rebuild intervened)
    "clamped",  # 1: the step was shortened to land on t_stop
    "n_out",  # fluid particles that left the domain in the last step
    "n_moved",  # particles a collision moved in this step
    "builds",  # list builds
    "early",  # list builds before they were due (a particle moved more than skin/2)
)
CLOCK = np.dtype([(k, np.float64) for k in CLOCK_FLOATS] + [(k, np.int64) for k in CLOCK_INTS])


def new_clock(dtype: np.dtype = CLOCK) -> np.ndarray:
    """A clock at t = 0 (``dt_min`` infinite until a step is done)."""
    c = np.zeros(1, dtype)
    c["dt_min"] = math.inf
    return c


def clock_arrays(clock: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The clock as the checkpoints' float and int arrays."""
    c = clock[0]
    return (np.array([c[k] for k in CLOCK_FLOATS], np.float64), np.array([c[k] for k in CLOCK_INTS], np.int64))


def set_clock(clock: np.ndarray, floats: np.ndarray, ints: np.ndarray) -> None:
    """Set the clock from the checkpoints' float and int arrays (``clock_arrays``)."""
    if floats.shape != (len(CLOCK_FLOATS),) or ints.shape != (len(CLOCK_INTS),):
        raise ValueError("the clock arrays do not have the clock's fields")
    for k, v in zip(CLOCK_FLOATS, floats):
        clock[k] = v
    for k, v in zip(CLOCK_INTS, ints):
        clock[k] = v
