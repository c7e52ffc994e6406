"""Is the hydrostatic tank's p_A error the acoustic oscillation or the level? For every run folder
of a sweep: the mean of p_A over the validation's window (``emps validate hydrostatic``: 1 s to the
end), and the level of a fitted damped oscillation (c + b (t - t_mid) + a exp(-(t - t0) / tau)
cos(w t + phi), w started at the record's strongest frequency), both against rho g h.

    emps sweep hydrostatic --param resolution.l0=0.024,0.012,0.006,0.003 --set output.snapshots=false \\
        --set output.vtu=false --out sweeps/res_hydrostatic --workers 1
    python benchmarks/hydrostatic_level.py sweeps/res_hydrostatic

docs/validation.md, "Resolution study".
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit


def fitted_level(t: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
    """(level c, amplitude a at the window's start, RMS residual) of the fit above; the best of
    eight starting phases."""
    t0, tm = t[0], 0.5 * (t[0] + t[-1])
    freq = np.fft.rfftfreq(len(t), t[1] - t[0])
    f0 = freq[1 + np.argmax(np.abs(np.fft.rfft(p - p.mean()))[1:])]

    def model(t, c, a, tau, w, phi, b):
        return c + b * (t - tm) + a * np.exp(-(t - t0) / tau) * np.cos(w * t + phi)

    best = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", (OptimizeWarning, RuntimeWarning))
        for phi in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
            try:
                q, _ = curve_fit(model, t, p, p0=[p.mean(), 2 * p.std(), 1.0, 2 * np.pi * f0, phi, 0.0], maxfev=20000)
            except RuntimeError:
                continue
            r = float(np.sqrt(np.mean((model(t, *q) - p) ** 2)))
            if best is None or r < best[2]:
                best = (float(q[0]), float(abs(q[1])), r)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="a folder written by emps sweep hydrostatic")
    a = ap.parse_args(argv)
    from emps.validation import VALIDATORS
    from emps.validation import metrics as M
    from emps.validation.rundata import RunData

    val = VALIDATORS["hydrostatic"]
    print(f"{'run':28s} {'mean (Pa)':>10s} {'error':>8s} {'fitted level':>12s} {'error':>8s} "
          f"{'amplitude':>9s} {'residual':>8s}")
    for run in sorted(Path(a.sweep).iterdir()):
        if not (run / "summary.json").is_file():
            continue
        rd = RunData.load(run)
        h, g, rho = val.theory(rd)
        t0, t1 = val.window(rd)
        t, p = np.asarray(rd.probes["t"]), np.asarray(rd.probes["p_A"])
        mean = M.window_stats(t, p, t0, t1)["mean"]
        m = (t >= t0) & (t <= t1)
        c, amp, res = fitted_level(t[m], p[m])
        th = rho * g * h
        print(f"{run.name:28s} {mean:10.0f} {mean / th - 1:+8.2%} {c:12.0f} {c / th - 1:+8.2%} {amp:9.0f} {res:8.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
