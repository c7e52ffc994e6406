"""Limits before allocation: the memory estimate counts particles exactly and bounds the arrays a run
holds; a case above the limit is refused (exit 2, one line) before any array is allocated."""

import math
import subprocess
import sys

import numpy as np
import pytest

import emps
from emps.case.schema import CaseError
from emps.runtime import resources
from emps.runtime.resources import check_memory, estimate_memory, parse_bytes


def lattice_neighbours(r: float, d: int) -> int:
    """Lattice points (spacing 1) strictly within r of a lattice point, by brute force."""
    k = int(math.ceil(r))
    ax = np.arange(-k, k + 1)
    g = np.meshgrid(*[ax] * d, indexing="ij")
    r2 = sum(a.astype(float) ** 2 for a in g)
    return int(np.count_nonzero(r2 < r * r)) - 1


CASES = [("dambreak", {}), ("dambreak", {"resolution.l0": 0.024}), ("hydrostatic", {}),
         ("dambreak", {"kernel.radius_density": 3.5, "kernel.radius_gradient": 2.1, "kernel.radius_laplacian": 2.1}),
         ("dambreak", {"case.dim": 3, "fluid.gravity": [0, 0, -9.8], "geometry.tank": [0.3, 0.1, 0.2],
                       "geometry.fluid.0.min": [0, 0, 0], "geometry.fluid.0.max": [0.1, 0.1, 0.1],
                       "resolution.l0": 0.025, "probes.1.point": [0, 0.05, 0.0125],
                       "probes.2.point": [0.3, 0.05, 0.0125]})]


@pytest.mark.parametrize("name,over", CASES)
def test_estimate_counts_particles_exactly_and_bounds_the_arrays(name, over):
    case = emps.load_case(name, over)
    est = estimate_memory(case)
    sim = emps.Simulation(case)
    p = sim.particles
    assert est.n_fluid == p.n_fluid  # one fluid block: the count is exact
    assert est.n_wall == p.n_wall + p.n_dummy  # the tank's wall lattice, by formula
    d = case.case.dim
    k = case.kernel
    r = max(k.radius_density, k.radius_gradient, k.radius_laplacian) + case.neighbours.skin
    exact = lattice_neighbours(r, d)  # a particle inside the undisturbed fluid
    ball = math.pi * r**2 if d == 2 else 4 / 3 * math.pi * r**3
    assert est.neighbours == pytest.approx(resources.NEIGHBOUR_MARGIN * ball, rel=1e-12)
    # the ball's volume is above its lattice count by 10-13 % at these radii, the margin adds 15 %
    assert exact < ball < 1.15 * exact
    sim.advance_engine(math.inf, max_steps=1)  # lists built, every buffer of the step in use
    eng = sim.engine
    assert eng.cnt[2, : p.n_list].max() <= est.neighbours  # the longest list (a fluid row)
    # every array the particles and the engine hold (x and u are views of xt and ut)
    held = {id(a): a for a in [p.xt, p.ut, p.kind, p.pressure, p.number_density, p.ids]}
    held.update({id(a): a for a in vars(eng).values() if isinstance(a, np.ndarray)})
    for record in (eng.fields, eng.work, eng.lists, eng.grid, eng.term_data, eng.motion):  # the step's state
        held.update({id(a): a for a in record if isinstance(a, np.ndarray)})
    assert sum(a.nbytes for a in held.values()) <= est.run_bytes


def test_refused_before_any_array_is_allocated(monkeypatch):
    import emps.runtime.simulation as simulation

    def no(*a, **k):
        raise AssertionError("allocated before the memory check")

    monkeypatch.setattr(simulation, "fluid_particles", no)
    monkeypatch.setattr(simulation.Particles, "from_blocks", no)
    monkeypatch.setenv("EMPS_MAX_MEMORY", "100K")
    with pytest.raises(CaseError, match=r"needs about .* GB of memory .* limit is 0\.0001 GB \(EMPS_MAX_MEMORY\)"):
        emps.Simulation(emps.load_case("dambreak"))


def test_cli_refuses_with_estimate_and_limit_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "emps", "run", "dambreak", "--out", str(tmp_path), "--set",
                        "limits.max_memory_gb=0.0001"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "resolution.l0" in r.stderr and "limits.max_memory_gb" in r.stderr and "GB" in r.stderr
    assert not (tmp_path / "probes.csv").exists()


@pytest.mark.parametrize("l0", [1e-7, 1e-300])
def test_absurd_resolution_is_refused_at_once(l0):
    # 1e-7 m in a 0.864 m tank: ~1e13 particles; counted by formula, not by building them
    with pytest.raises(CaseError, match="resolution.l0"):
        check_memory(emps.load_case("dambreak", {"resolution.l0": l0}))


def test_limit_sources(monkeypatch):
    case = emps.load_case("dambreak")
    monkeypatch.delenv("EMPS_MAX_MEMORY", raising=False)
    limit, src = resources.memory_limit(case)
    assert 0 < limit < math.inf and "memory" in src
    monkeypatch.setenv("EMPS_MAX_MEMORY", "2G")
    assert resources.memory_limit(case) == (2e9, "EMPS_MAX_MEMORY")
    limited = emps.load_case("dambreak", {"limits.max_memory_gb": 3})
    assert resources.memory_limit(limited) == (3e9, "limits.max_memory_gb")
    monkeypatch.setenv("EMPS_MAX_MEMORY", "lots")
    with pytest.raises(CaseError, match="EMPS_MAX_MEMORY"):
        resources.memory_limit(case)


@pytest.mark.parametrize("text,value", [("8G", 8e9), ("512M", 512e6), ("1.5e9", 1.5e9), ("2GiB", 2 * 2**30),
                                        ("100k", 1e5), (" 3 gb ", 3e9)])
def test_parse_bytes(text, value):
    assert parse_bytes(text) == value


@pytest.mark.parametrize("text", ["", "G", "-1G", "0", "1X", "1e999"])
def test_parse_bytes_refuses(text):
    with pytest.raises(ValueError):
        parse_bytes(text)
