"""What the fluid at a pressure sensor does around the first impact: every fluid particle near a
point, at a few times, with its velocity, number density and pressure.

    python benchmarks/impact_corner.py                       # Lobovsky P1 corner, 0.443-0.462 s
    python benchmarks/impact_corner.py --case lobovsky --times 0.44 0.45 --point 1.61 0.0 --box 0.06 0.04

Runs the case from the start on the fast engine (no outputs) and prints, at each time, the fluid
particles inside the box of half-widths ``--box`` around ``--point`` (closest to the wall first),
pressures in rho g H with H the height of the water column (as ``emps validate`` scales them).
docs/validation.md, "Impact peaks".
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="lobovsky")
    ap.add_argument("--times", type=float, nargs="+", default=[0.443, 0.446, 0.449, 0.452, 0.456, 0.462])
    ap.add_argument("--point", type=float, nargs="+", default=[1.61, 0.0], help="the sensor's corner (m)")
    ap.add_argument("--box", type=float, nargs="+", default=[0.06, 0.04], help="half-widths (m) of the box shown")
    ap.add_argument("--rows", type=int, default=12, help="particles shown per time")
    a = ap.parse_args(argv)
    from emps import Simulation, load_case
    from emps.validation.cases import _column

    case = load_case(a.case, {"output.vtu": False, "output.snapshots": False})
    sim = Simulation(case)
    sim.compile()
    p = sim.particles
    nf = p.n_fluid
    _, height, g, rho = _column(case)
    rho_g_h = rho * g * height
    n0 = sim.params.n0
    point, box = np.array(a.point), np.array(a.box)
    for t in sorted(a.times):
        sim.advance_engine(t)
        n = sim.engine.number_density()
        x, u = p.x[:nf], p.u[:nf]
        near = np.nonzero((np.abs(x - point) <= box).all(axis=1))[0]
        near = near[np.argsort(np.abs(x[near, 0] - point[0]))]
        print(f"t = {sim.t:.4f} s: {len(near)} fluid particles within {box} m of {point} m")
        for i in near[: a.rows]:
            pos = ", ".join(f"{v:.4f}" for v in x[i])
            vel = ", ".join(f"{v:+.2f}" for v in u[i])
            print(f"  x = ({pos}) m  u = ({vel}) m/s  n/n0 = {n[i] / n0:.3f}  "
                  f"P = {p.pressure[i] / rho_g_h:.2f} rho g H")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
