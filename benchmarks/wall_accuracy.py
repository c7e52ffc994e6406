"""Accuracy side by side of the two wall models (issue 3): the report's hydrostatic tank (p_A over
1-3 s against rho g h) and dam break (surge front against Martin & Moyce, RMS in Z), full length.

    python benchmarks/wall_accuracy.py [--out runs/wall_accuracy] [--set KEY=VALUE ...]

Runs the four simulations one after the other (about 10 minutes on 2 cores), keeps their output
folders, prints a markdown table for docs/results.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import emps
from emps.validation.reference import front_error, hydrostatic_error

MODELS = ("particles", "one-layer")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/wall_accuracy")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    rows = []
    for case in ("hydrostatic", "dambreak"):
        for model in MODELS:
            over = args.overrides + [f"wall.model={model}", "output.vtu=false"]
            res = emps.run(case, out=Path(args.out) / f"{case}_{model}", overrides=over)
            s, pr = res.summary, res.probes
            w = s["derived"]["wall"]
            row = {"case": case, "model": model, "status": s["status"], "steps": s["steps"],
                   "particles": s["n_fluid"] + s["n_wall"] + s["n_dummy"], "out": s["n_out"],
                   "over_top": sum(o["position"][-1] >= 2 * res.summary["parameters"]["geometry"]["tank"][-1] - 1e-9
                                   for o in s["particles_out"]),
                   "wall_s": s["wall_time_s"], "activations": w.get("impermeability_activations", "-")}
            if case == "hydrostatic":
                rho, g = 1000.0, 9.8
                depth = res.summary["parameters"]["geometry"]["fluid"][0]["max"][-1]
                e = hydrostatic_error(pr["t"], pr["p_A"], rho, g, depth, 1.0, 3.0)
                row["accuracy"] = (f"p_A mean {e['mean_Pa']:.0f} Pa ({e['relative_error']:+.1%} of rho g h = "
                                   f"{e['theory_Pa']:.1f}), std {e['std_Pa']:.0f} Pa, "
                                   f"max-min {e['peak_to_peak_Pa']:.0f} Pa")
            else:
                a = res.summary["parameters"]["geometry"]["fluid"][0]["max"][0]
                e = front_error(pr["t"], pr["front"], a, 9.8)
                row["accuracy"] = f"front RMS {e['rms_Z']:.3f}, bias {e['bias_Z']:+.3f} in Z ({e['n_points']} points)"
            rows.append(row)
            print(row, flush=True)
    print("\n| case | wall model | status | particles | steps | loop time (s) | accuracy "
          "| left the domain (over the top) | f_imp activations |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['model']} | {r['status']} | {r['particles']} | {r['steps']} | {r['wall_s']:.1f} | "
              f"{r['accuracy']} | {r['out']} ({r['over_top']}) | {r['activations']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
