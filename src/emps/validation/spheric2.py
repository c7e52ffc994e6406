"""Validation of ``dambreak3d``: SPHERIC benchmark Test 2, the MARIN dam break with a box.

Reference: the measured pressures P1-P8 (Pa) and water heights H1-H4 (m) of the MARIN experiment
(Kleefsman, K.M.T., Fekken, G., Veldman, A.E.P., Iwanowski, B. & Buchner, B. (2005) J. Comput.
Phys. 206, 363-393), file ``spheric_test2_marin_dambreak_obstacle_exp.csv`` (provenance, probe
positions and the warning on the swapped H1/H3 labels in its header). The case names its gauges
as the file's columns, so each simulated series is compared with the column of the same name.

Figures, all fixed before any run was compared with the experiment:

- impact of a pressure sensor: the first time p reaches ``IMPACT_THRESHOLD_PA`` = 500 Pa (the
  header quotes the experiment's P1 first exceeding it at 0.393 s; the sensors read below
  ~100 Pa before the water arrives), linear between samples; the peak is the largest p within
  ``PEAK_WINDOW_S`` after it (the experiment's P1-P4 peaks come 0.02-0.07 s after the rise);
- pressure RMS: of p_sim - p_exp at the experiment's samples over 0-6 s (information only);
- water heights: RMS and mean of h_sim - h_exp at the experiment's samples over 0-6 s.

Bounds (issue 7): P1 impact within 0.05 s of the experiment's, P1 peak within 40 %, H2 and H4 RMS
below 0.05 m.
"""

from __future__ import annotations

import numpy as np

from emps.validation import metrics as M
from emps.validation.base import PEAK_AVERAGE_S, Validator, _plt, _save, averaged_peak_metric, metric
from emps.validation.cases import curve_metric
from emps.validation.reference import load_reference

DATA = "spheric_test2_marin_dambreak_obstacle_exp.csv"
PRESSURES = tuple(f"P{k}" for k in range(1, 9))
LEVELS = ("H1", "H2", "H3", "H4")
IMPACT_THRESHOLD_PA = 500.0
PEAK_WINDOW_S = 0.1
T_MAX = 6.0
P1_IMPACT_BOUND_S = 0.05
P1_PEAK_BOUND = 0.40
LEVEL_RMS_BOUND_M = 0.05
#: where the case puts each sensor (data header), for the report
WHERE = {**{f"P{k}": "on the box face towards the water" for k in (1, 2, 3, 4)},
         **{f"P{k}": "on the box top" for k in (5, 6, 7, 8)},
         "H1": "gauge at x = 1.488 m (the file's 'H1' column)", "H2": "gauge at x = 0.992 m",
         "H3": "gauge at x = 0.496 m (the file's 'H3' column)", "H4": "gauge at x = 2.638 m (in the column)"}


def experiment() -> dict[str, np.ndarray]:
    """The experiment's series by the case's probe names (``t`` in s, P in Pa, H in m)."""
    r = load_reference(DATA)
    out = {"t": r["t_s"]}
    for k in range(1, 9):
        out[f"P{k}"] = r[f"P{k}_Pa"]
    out["H1"] = r["H1_m_label_as_in_file"]
    out["H2"] = r["H2_m"]
    out["H3"] = r["H3_m_label_as_in_file"]
    out["H4"] = r["H4_m"]
    return out


def _impulse(t, p, t0):
    if not np.isfinite(t0):
        return float("nan")
    sel = (t >= t0) & (t <= t0 + PEAK_WINDOW_S)
    if sel.sum() < 2 or t[-1] < t0 + PEAK_WINDOW_S:  # the run ends inside the window
        return float("nan")
    return float(np.trapezoid(p[sel], t[sel]))


class SphericTest2(Validator):
    name = "dambreak3d"
    title = "SPHERIC Test 2 (MARIN 3D dam break with a box) against the experiment"
    key_metrics = ("P1_impact_time", "P1_peak", "H2_rms", "H4_rms")

    def metrics(self, rd):
        ex = experiment()
        t = rd.probes["t"]
        te = ex["t"]
        in_e = te <= T_MAX
        m = {}
        for name in PRESSURES:
            if name not in rd.probes:
                continue
            es = M.impact(t, rd.probes[name], IMPACT_THRESHOLD_PA, PEAK_WINDOW_S)
            ee = M.impact(te, ex[name], IMPACT_THRESHOLD_PA, PEAK_WINDOW_S)
            where = f"sensor {name} {WHERE[name]}"
            m[f"{name}_impact_time"] = metric(
                es["impact_time"], "s",
                f"{where}: first time p reaches {IMPACT_THRESHOLD_PA:g} Pa (linear between samples)",
                reference=ee["impact_time"], bound=P1_IMPACT_BOUND_S if name == "P1" else None)
            m[f"{name}_peak"] = metric(
                es["peak"], "Pa", f"{where}: largest p within {PEAK_WINDOW_S:g} s after the impact time; simulation "
                "sampled at output.probe_interval, experiment at about 1 kHz", reference=ee["peak"], relative=True,
                bound=P1_PEAK_BOUND if name == "P1" else None)
            m[f"{name}_peak_10ms"] = averaged_peak_metric(
                (t, rd.probes[name], es["impact_time"]), (te, ex[name], ee["impact_time"]), PEAK_WINDOW_S,
                PEAK_AVERAGE_S, "Pa", f"{where}: largest {1000 * PEAK_AVERAGE_S:g} ms running mean of p centred within "
                f"{PEAK_WINDOW_S:g} s after the impact time")
            m[f"{name}_peak_time"] = metric(es["peak_time"], "s", f"{where}: time of the peak",
                                            reference=ee["peak_time"])
            m[f"{name}_impulse"] = metric(
                _impulse(t, rd.probes[name], es["impact_time"]), "Pa s", f"{where}: integral of p over the "
                f"{PEAK_WINDOW_S:g} s after the impact time (trapezoids; less sensitive to the sampling and to "
                "acoustic spikes than the peak; added after the first comparison, information only)",
                reference=_impulse(te, ex[name], ee["impact_time"]), relative=True)
            e = M.curve_error(t, rd.probes[name], te[in_e], ex[name][in_e])
            m[f"{name}_rms"] = curve_metric(e["rms"], "Pa", f"{where}: RMS of p_sim - p_exp at the experiment's "
                                            f"samples over 0-{T_MAX:g} s within the run ({e['n_points']} points)")
        for name in LEVELS:
            if name not in rd.probes:
                continue
            e = M.curve_error(t, rd.probes[name], te[in_e], ex[name][in_e])
            where = f"water height {name}, {WHERE[name]}"
            bound = LEVEL_RMS_BOUND_M if name in ("H2", "H4") else None
            m[f"{name}_rms"] = curve_metric(e["rms"], "m", f"{where}: RMS of h_sim - h_exp at the experiment's samples "
                                            f"over 0-{T_MAX:g} s within the run ({e['n_points']} points)", bound=bound)
            m[f"{name}_bias"] = curve_metric(e["bias"], "m", f"{where}: mean of h_sim - h_exp (same points)")
        return m

    def overlay(self, runs, folder):
        ex = experiment()
        plt = _plt()
        out = []
        fig, axes = plt.subplots(4, 2, figsize=(11, 11), dpi=100, sharex=True)
        for ax, name in zip(axes.T.ravel(), PRESSURES):
            ax.plot(ex["t"], ex[name], color="k", lw=0.9, label="experiment (MARIN)", zorder=3)
            for label, rd in runs:
                if name in rd.probes:
                    ax.plot(rd.probes["t"], rd.probes[name], lw=0.7, label=label)
            ax.set_xlim(0, T_MAX)
            ax.set_title(f"{name} ({WHERE[name]})", fontsize=9)
            ax.set_ylabel("p (Pa)")
            ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("SPHERIC Test 2: pressure on the box")
        _save(fig, folder / "pressure.png")
        out.append(("Pressure P1-P8 against the experiment", "pressure.png"))
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
        for ax, name in zip(axes, ("P1", "P3")):
            ax.plot(ex["t"], ex[name], color="k", lw=1.0, label="experiment (MARIN)", zorder=3)
            for label, rd in runs:
                if name in rd.probes:
                    ax.plot(rd.probes["t"], rd.probes[name], lw=0.9, label=label)
            ax.set_xlim(0.3, 0.8)
            ax.set_title(f"{name}, first impact")
            ax.set_xlabel("t (s)")
            ax.set_ylabel("p (Pa)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        _save(fig, folder / "impact.png")
        out.append(("First impact on P1 and P3", "impact.png"))
        fig, axes = plt.subplots(2, 2, figsize=(11, 7), dpi=100)
        for ax, name in zip(axes.ravel(), LEVELS):
            ax.plot(ex["t"], ex[name], color="k", lw=0.8, label="experiment (MARIN)")
            for label, rd in runs:
                if name in rd.probes:
                    ax.plot(rd.probes["t"], rd.probes[name], lw=0.9, label=label)
            ax.set_xlim(0, T_MAX)
            ax.set_title(f"{name} ({WHERE[name]})", fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("h (m)")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("SPHERIC Test 2: water heights")
        _save(fig, folder / "levels.png")
        out.append(("Water heights H1-H4 against the experiment", "levels.png"))
        return out
