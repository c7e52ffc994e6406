"""The passes compiled ahead by ``stepper.warmup`` (in the helper process of a first compile) are
the very specialisations the driver asks for: a run afterwards compiles no pass again."""

import math

import pytest

from emps import Simulation, load_case
from emps.stepper import passes
from emps.stepper.warmup import compile_passes

#: the compiled parallel loops of the passes this case runs (``passes.STAGES``)
PASSES = tuple(getattr(passes, f"_{name}_loop") for name in ("predict", "density", "density_rows",
                                                            "density_rows_serial", "walls", "smooth", "pmin", "correct"))


@pytest.mark.parametrize("wall", ["particles", "one-layer"])
def test_the_warmed_passes_are_the_ones_the_driver_calls(wall):
    over = {"resolution.l0": 0.024, "wall.model": wall, "output.vtu": False, "output.snapshots": False}
    case = load_case("dambreak", {**over, "resolution.l0": 0.108})  # the coarse copy the helper builds
    compile_passes(case)
    before = [len(f.signatures) for f in PASSES]
    assert min(before) >= 1
    sim = Simulation(load_case("dambreak", {**over, "pressure.smoothing": 0.3, "gradient.model": "cmps"}))
    sim.advance_engine(math.inf, max_steps=20)  # every pass runs (smoothing, P_min), lists rebuilt
    assert [len(f.signatures) for f in PASSES] == before  # nothing compiled anew
