"""The step's records (``emps.stepper.state``) and the rule that keeps them safe in parallel loops.

numba 0.68 loses the writes a parallel loop makes through a named tuple's attribute (numba issues
5872, 7135, 10338), even through a local name taken before the loop: the passes therefore hand
the arrays themselves to their parallel loops (``_<pass>_loop``). ``test_numba_still_loses_*``
keeps a reproducer: when a numba release fixes the bug it fails, and the rule may go.
"""

import ast
import inspect
import math
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit, prange
from numba.core.dispatcher import Dispatcher

import emps.neighbours.celllists as celllists
import emps.stepper.passes as passes
import emps.walls.motion as motion
from emps.stepper.state import CLOCK, CLOCK_FLOATS, CLOCK_INTS, clock_arrays, new_clock, set_clock


class _Pair(NamedTuple):
    a: np.ndarray
    b: np.ndarray


@njit(parallel=True)
def _write_through_record(r, n):
    for i in prange(n):
        b = r.b
        b[i] = 5.0


def test_numba_still_loses_writes_through_a_record_in_a_parallel_loop():
    r = _Pair(np.zeros(8), np.zeros(8))
    _write_through_record(r, 8)
    assert np.all(r.b == 0.0), "numba writes through records in parallel loops now: the passes may take records"


#: parameters of a parallel loop that may be read by attribute: named tuples of numbers only
SCALAR_RECORDS = {"prm"}


def _parallel_functions():
    for mod in (passes, celllists, motion):
        for name, obj in vars(mod).items():
            if isinstance(obj, Dispatcher) and obj.targetoptions.get("parallel"):
                yield mod.__name__, name, obj.py_func


@pytest.mark.parametrize("where", [f"{m}.{n}" for m, n, _ in _parallel_functions()])
def test_parallel_loops_take_no_record_of_arrays(where):
    """A parallel function reads no attribute of a parameter but ``prm`` (numbers) and array
    attributes: every array it writes is an argument of its own."""
    fn = {f"{m}.{n}": f for m, n, f in _parallel_functions()}[where]
    tree = ast.parse(inspect.cleandoc("\n" + inspect.getsource(fn)))
    params = {a.arg for a in tree.body[0].args.args}
    bad = [f"{node.value.id}.{node.attr}" for node in ast.walk(tree)
           if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in params
           and node.value.id not in SCALAR_RECORDS and node.attr not in ("shape", "ndim", "size")]
    assert not bad, f"{where} reads {bad}: take the arrays out of the record in the pass that calls it"


def test_there_are_parallel_loops_to_check():
    names = {n for _, n, _ in _parallel_functions()}
    assert {"_predict_loop", "_density_loop", "_correct_loop", "_build_lists_loop", "_place_loop"} <= names


def test_clock_round_trips_through_the_checkpoint_arrays():
    """The clock as the checkpoints store it (the older two arrays, float then int fields)."""
    c = new_clock()
    assert math.isinf(c["dt_min"][0]) and c["steps"][0] == 0
    for k, name in enumerate(CLOCK_FLOATS):
        c[name] = 0.5 + k
    for k, name in enumerate(CLOCK_INTS):
        c[name] = 10 + k
    floats, ints = clock_arrays(c)
    assert floats.tolist() == [0.5 + k for k in range(len(CLOCK_FLOATS))]
    assert ints.tolist() == [10 + k for k in range(len(CLOCK_INTS))]
    d = new_clock()
    set_clock(d, floats, ints)
    assert d.tobytes() == c.tobytes()
    assert CLOCK.names == CLOCK_FLOATS + CLOCK_INTS
    with pytest.raises(ValueError):
        set_clock(d, floats[:-1], ints)
