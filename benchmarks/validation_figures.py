"""The validation figures that every optimisation must keep: dam-break front against Martin &
Moyce (RMS and bias in Z, ``emps.validation.reference.front_error``) and the hydrostatic p_A mean
over 1-3 s (``hydrostatic_error``), default settings, full runs (1.5 s and 3 s).

    python benchmarks/validation_figures.py [--perturb 1e-12] [--out runs/validation]

``--perturb EPS`` moves every fluid particle by EPS m (x and y) before the start: the spread this
causes measures how much the figures depend on rounding-level differences alone (these flows
amplify them), against which a change that only reorders floating-point operations is judged.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--perturb", type=float, default=0.0)
    ap.add_argument("--out", default="runs/validation")
    ap.add_argument("--cases", nargs="+", default=["dambreak", "hydrostatic"])
    a = ap.parse_args(argv)
    from emps import Simulation, load_case
    from emps.validation.reference import front_error, hydrostatic_error

    out = Path(a.out)
    res = {"perturb_m": a.perturb}
    for name in a.cases:
        case = load_case(name, {"output.vtu": False, "output.snapshots": False})
        sim = Simulation(case)
        if a.perturb:
            sim.particles.x[: sim.particles.n_fluid] += a.perturb
        t0 = time.perf_counter()
        r = sim.run(out / name, progress=False)
        wall = time.perf_counter() - t0
        s = r.summary
        res[name] = {"steps": s["steps"], "loop_s": s["wall_time_s"], "run_s": wall, "n_out": s["n_out"]}
        if name == "dambreak":
            fe = front_error(r.probes["t"], r.probes["front"], 0.216, 9.8)
            res[name].update(front_rms_Z=fe["rms_Z"], front_bias_Z=fe["bias_Z"], front_points=fe["n_points"])
        if name == "hydrostatic":
            he = hydrostatic_error(r.probes["t"], r.probes["p_A"], 1000.0, 9.8, 0.432, 1.0, 3.0)
            res[name].update(pA_mean_Pa=he["mean_Pa"], pA_rel_error=he["relative_error"], pA_std_Pa=he["std_Pa"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
