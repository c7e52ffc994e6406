"""3D hydrostatic tank, both wall models: the pressure on the bottom within 5 % of rho g h.

"p at the bottom" is the mean of nine pressure probes on the floor (a 3 x 3 grid at 1/4, 1/2 and
3/4 of the tank's width and length) over a time window after the start-up transient: the E-MPS
pressure of a still tank oscillates by 5-10 % over 0.1 s windows at these coarse sizes (measured
at l0 = 0.02 m, re = 2.1 l0), so single probes at single times say little; the mean over the
floor and over half a second or more is the hydrostatic load. The bound is the issue's 5 %.
The fast test is coarse (640 fluid particles, 1 s); the slow one finer and longer."""

import numpy as np
import pytest

from emps import Simulation, load_case

BOUND = 0.05  # the acceptance figure


def _case(model, l0, size, depth, end):
    pts = [[a * size, b * size, 0.0] for a in (0.25, 0.5, 0.75) for b in (0.25, 0.5, 0.75)]
    data = {"case": {"name": "hydro3d", "dim": 3},
            "time": {"end": end},
            "fluid": {"viscosity": 1e-3, "gravity": [0.0, 0.0, -9.8], "sound_speed": 20.0},
            "resolution": {"l0": l0},
            "kernel": {"radius_density": 2.1, "radius_gradient": 2.1, "radius_laplacian": 2.1},
            "pressure": {"delta": 0.25},
            "wall": {"model": model},
            "geometry": {"tank": [size, size, depth + 4 * l0],
                         "fluid": [{"min": [0.0] * 3, "max": [size, size, depth]}]},
            "probes": [{"name": f"p{k}", "kind": "pressure", "point": p} for k, p in enumerate(pts)],
            "output": {"vtu": False, "snapshots": False, "probe_interval": 0.005},
            "checkpoint": {"every_seconds": 0}}
    return load_case(data)


def _bottom_error(model, l0, size, depth, end, t0, tmp_path):
    case = _case(model, l0, size, depth, end)
    res = Simulation(case).run(tmp_path / model, progress=False)
    assert res.status == "completed"
    t = res.probes["t"]
    p = np.mean([res.probes[f"p{k}"] for k in range(9)], axis=0)
    sel = t >= t0
    assert sel.sum() > 50
    out = res.summary["n_out"]
    return p[sel].mean() / (case.fluid.density * 9.8 * depth) - 1.0, out


@pytest.mark.parametrize("model", ["particles", "one-layer"])
def test_hydrostatic_3d_bottom_pressure(model, tmp_path):
    err, out = _bottom_error(model, 0.02, 0.16, 0.2, 1.0, 0.4, tmp_path)
    assert out == 0
    assert abs(err) <= BOUND, f"{model}: bottom pressure {err:+.2%} from rho g h"


@pytest.mark.slow
@pytest.mark.parametrize("model", ["particles", "one-layer"])
def test_hydrostatic_3d_bottom_pressure_fine(model, tmp_path):
    err, out = _bottom_error(model, 0.015, 0.18, 0.3, 2.5, 1.0, tmp_path)
    assert out == 0
    assert abs(err) <= BOUND, f"{model}: bottom pressure {err:+.2%} from rho g h"
