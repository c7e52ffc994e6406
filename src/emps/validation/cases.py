"""What each built-in case is validated against, the error figures, and the plots.

A validator turns a run (``RunData``) into metrics, each a dict with ``value``, ``unit`` and
``definition``, and where the run is compared with something, ``reference`` (the experiment's or
the theory's value), ``error`` and, where emps states one, ``bound`` and ``pass``. The geometry
(column width, height), gravity and density come from the run's own resolved parameters, so a
run with other settings (a sweep over ``l0``, say) is judged in the right units.

References (files in ``emps/data``, provenance in their headers):

- Martin, J.C. & Moyce, W.J. (1952) Phil. Trans. R. Soc. Lond. A 244, 312-324: surge front,
  n^2 = 2, Table 2; Z = z/a against T = t sqrt(2g/a).
- Koshizuka, S. & Oka, Y. (1996) Nucl. Sci. Eng. 123, 421-434: the experiment they show
  (Koshizuka et al. 1995) and their MPS result, z/L against t sqrt(2g/L).
- Lobovsky, L. et al. (2014) J. Fluids Struct. 48, 407-434, H = 300 mm: one impact realisation
  of the wall pressures (20 kHz) and the water levels, in t sqrt(g/H), p/(rho g H), h/H.
"""

from __future__ import annotations

import math

import numpy as np

from emps.outputs.probes import PressureProbe
from emps.particles import FLUID
from emps.validation import metrics as M
from emps.validation.base import PEAK_AVERAGE_S, Validator, _plt, _save, averaged_peak_metric, metric
from emps.validation.reference import MM_FRONT_N2_2, load_reference
from emps.validation.rundata import RunData

KO_EXP = "koshizuka1995_exp_front_pysph.csv"
KO_MPS = "koshizuka_oka1996_MPS_front_pysph.csv"
LOB_PRESSURE = {f"P{k}": f"lobovsky2014_H300_pressure_sensor{k}_tnlsph.csv" for k in (1, 2, 3, 4)}
LOB_LEVEL = {
    "H1": ["lobovsky2014_H300_waterlevel_H1_2_ETSIN01_tnlsph.csv"],
    "H2": ["lobovsky2014_H300_waterlevel_H2_3_ETSIN02_tnlsph.csv",
           "lobovsky2014_H300_waterlevel_H2_4_ETSIN01_tnlsph.csv"],
    "H3": ["lobovsky2014_H300_waterlevel_H3_3_ETSIN02_tnlsph.csv",
           "lobovsky2014_H300_waterlevel_H3_4_ETSIN01_tnlsph.csv"],
    "H4": ["lobovsky2014_H300_waterlevel_H4_4_ETSIN02_tnlsph.csv",
           "lobovsky2014_H300_waterlevel_H4_5_ETSIN01_tnlsph.csv"],
}
#: Lobovsky impact detection, in p/(rho g H) and t sqrt(g/H): the first crossing of 0.1 (8-20 times
#: the largest reading of the sensors before the impact, 0.005-0.012), and the first-impact peak
#: within one unit of t sqrt(g/H) after it (the experiment's peaks of P1-P3 come 0.01-0.2 after the
#: rise).
IMPACT_THRESHOLD, IMPACT_WINDOW = 0.1, 1.0
#: Dam-break front bound (Z RMS against Martin & Moyce), the issue's acceptance figure.
FRONT_RMS_BOUND = 0.15
#: Lobovsky P1 first-impact peak: within 30 % of the experiment's (the issue's acceptance figure;
#: peaks of single realisations scatter by tens of per cent between repetitions, Lobovsky 2014).
P1_PEAK_BOUND = 0.30
#: Hydrostatic p_A: mean within 5 % of rho g h (the report's resolution, docs/method.md).
P_A_BOUND = 0.05
ROUGH_BIN_S = 0.001  # s: the Lobovsky roughness metric's bins (1 kHz, below both records' rates)
ROUGH_SMOOTH_S = 0.005  # s: and its running mean


def curve_metric(value, unit: str, definition: str, bound=None) -> dict:
    """A figure of the difference between a simulated and a reference curve (RMS, bias, largest
    |difference|): its reference is 0, a perfect match, so the report's reference column is filled
    and ``error`` is the figure itself (the data compared with are named in the definition)."""
    return metric(value, unit, definition + "; reference 0 (a perfect match)", reference=0.0, bound=bound)


def _column(case):
    """Width a, height, gravity |g| and density of the case's (first) fluid column."""
    b = case.geometry.fluid[0]
    a = b.max[0] - b.min[0]
    h = b.max[-1] - b.min[-1]
    return a, h, float(np.linalg.norm(case.fluid.gravity)), case.fluid.density


# -- surge fronts -----------------------------------------------------------------------------
def _front_TZ(rd: RunData):
    a, h, g, _ = _column(rd.case)
    n = math.sqrt(h / a)
    return rd.probes["t"] * n * math.sqrt(g / a), rd.probes["front"] / a


def _front_metrics(rd: RunData, ref: dict, what: str, z_max: float | None, bound=None, prefix="front") -> dict:
    T, Z = _front_TZ(rd)
    Te, Ze = ref["T"], ref["Z"]
    if z_max is not None:
        sel = Ze <= z_max
        Te, Ze = Te[sel], Ze[sel]
    e = M.curve_error(T, Z, Te, Ze)
    rng = f"Z_ref <= {z_max:g}" if z_max is not None else "its whole range"
    base = (f"surge front Z = z/a (z: the front probe, the rightmost particle of the largest fluid cluster carried on "
            f"along the floor, from the back wall) against "
            f"{what} at equal T = n t sqrt(g/a) (n^2 = column height / a), simulation interpolated at the "
            f"reference's T over {rng} within the run ({e['n_points']} points)")
    return {
        f"{prefix}_rms_Z": curve_metric(e["rms"], "1", "RMS of Z_sim - Z_ref; " + base, bound=bound),
        f"{prefix}_max_abs_Z": curve_metric(e["max_abs"], "1", "largest |Z_sim - Z_ref|; " + base),
        f"{prefix}_bias_Z": curve_metric(e["bias"], "1", "mean of Z_sim - Z_ref (> 0: ahead); " + base),
    }


def _ref_front(name):
    r = load_reference(name)
    cols = list(r)
    return {"T": r[cols[0]], "Z": r[cols[1]]}


def _front_plot(runs, folder, refs, fname, title, z_max=None):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)
    for label, rd in runs:
        T, Z = _front_TZ(rd)
        ax.plot(T, Z, lw=1.4, label=label)
    markers = iter("osD^v")
    for label, ref in refs:
        ax.plot(ref["T"], ref["Z"], next(markers), ms=5, mfc="none", color="k" if "xperiment" in label else "0.45",
                label=label)
    if z_max is not None:
        ax.axhline(z_max, color="0.7", lw=0.8, ls=":")
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z = z/a")
    ax.set_xlim(0, 3.5)
    ax.set_ylim(0.8, 4.2)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    _save(fig, folder / fname)
    return (title, fname)


def _time_plot(runs, folder, probe, fname, title, scale=1.0, unit="Pa", theory=None, ylim=None):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for label, rd in runs:
        if probe in rd.probes:
            ax.plot(rd.probes["t"], rd.probes[probe] / scale, lw=0.9, label=label)
    if theory is not None:
        ax.axhline(theory / scale, color="k", ls="--", lw=1, label="theory rho g h")
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{probe} ({unit})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    _save(fig, folder / fname)
    return (title, fname)


class DamBreak(Validator):
    name = "dambreak"
    title = "Dam break (the report's case) against Martin & Moyce (1952), n^2 = 2"
    key_metrics = ("front_rms_Z", "front_bias_Z")
    z_max = 3.8  # Z = 4 is the far wall of the 4a tank: the front meets it there

    def metrics(self, rd):
        m = _front_metrics(rd, _ref_front(MM_FRONT_N2_2), "Martin & Moyce (1952) n^2 = 2 Table 2", self.z_max,
                           bound=FRONT_RMS_BOUND)
        t = rd.probes["t"]
        for name, where in (("p_C", "on the downstream wall (the report's C point, Figure 15)"),
                            ("p_B", "on the back wall (the report's B point, Figure 16)")):
            if name in rd.probes and len(t):
                k = int(np.nanargmax(rd.probes[name]))
                m[f"{name}_max_Pa"] = metric(rd.probes[name][k], "Pa",
                                             f"largest pressure {where} (no experiment to compare with)")
                m[f"{name}_max_time_s"] = metric(t[k], "s", f"time of {name}_max_Pa")
        return m

    def overlay(self, runs, folder):
        refs = [("experiment: Martin & Moyce 1952, n^2=2 (Table 2)", _ref_front(MM_FRONT_N2_2))]
        out = [_front_plot(runs, folder, refs, "front.png", "Surge front (report's Figure 14)", self.z_max)]
        out.append(_time_plot(runs, folder, "p_C", "p_C.png", "Pressure at C, downstream wall (report's Figure 15)"))
        out.append(_time_plot(runs, folder, "p_B", "p_B.png", "Pressure at B, back wall (report's Figure 16)"))
        return out


class KoshizukaOka(Validator):
    name = "koshizuka_oka"
    title = "Dam break of Koshizuka & Oka (1996) against their experiment"
    key_metrics = ("front_rms_Z", "front_bias_Z")

    def metrics(self, rd):
        m = _front_metrics(rd, _ref_front(KO_EXP), "the experiment shown by Koshizuka & Oka 1996 "
                           "(Koshizuka et al. 1995)", None)
        m.update(_front_metrics(rd, _ref_front(KO_MPS), "the original MPS result of Koshizuka & Oka 1996 "
                                "(numerical, for reference)", None, prefix="front_vs_mps1996"))
        m.update({k.replace("front_", "front_vs_mm1952_"): v for k, v in _front_metrics(
            rd, _ref_front(MM_FRONT_N2_2), "Martin & Moyce (1952) n^2 = 2 Table 2", 3.8).items()})
        return m

    def overlay(self, runs, folder):
        return [_front_plot(runs, folder, [("experiment: Koshizuka et al. 1995 (in KO96)", _ref_front(KO_EXP)),
                                           ("MPS: Koshizuka & Oka 1996", _ref_front(KO_MPS)),
                                           ("experiment: Martin & Moyce 1952 (Table 2)", _ref_front(MM_FRONT_N2_2))],
                            "front.png", "Surge front, L = 0.146 m")]


# -- Lobovsky ---------------------------------------------------------------------------------
def _lob_scales(case):
    _, H, g, rho = _column(case)
    return H, g, rho, math.sqrt(g / H)


def _two_cols(name):
    r = load_reference(name)
    cols = list(r)
    return r[cols[0]], r[cols[1]]


class Lobovsky(Validator):
    name = "lobovsky"
    title = "Lobovsky et al. (2014), H = 300 mm, in 2D: wall pressures and water levels"
    key_metrics = ("P1_impact_time", "P1_first_peak", "P1_impulse", "H2_rms", "H4_rms")

    def metrics(self, rd):
        H, g, rho, s = _lob_scales(rd.case)
        ts = rd.probes["t"] * s
        m = {}
        for name, f in LOB_PRESSURE.items():
            if name not in rd.probes:
                continue
            te, pe = _two_cols(f)
            ps = rd.probes[name] / (rho * g * H)
            es = M.impact(ts, ps, IMPACT_THRESHOLD, IMPACT_WINDOW)
            ee = M.impact(te, pe, IMPACT_THRESHOLD, IMPACT_WINDOW)
            where = f"sensor {name} on the downstream wall"
            m[f"{name}_impact_time"] = metric(es["impact_time"], "t sqrt(g/H)", f"{where}: first time p/(rho g H) "
                                              f"reaches {IMPACT_THRESHOLD} (linear between samples)",
                                              reference=ee["impact_time"])
            m[f"{name}_first_peak"] = metric(
                es["peak"], "p/(rho g H)", f"{where}: largest p/(rho g H) within {IMPACT_WINDOW} of t sqrt(g/H) after "
                "the impact time; simulation sampled at output.probe_interval, experiment at 20 kHz (one realisation)",
                reference=ee["peak"], relative=True, bound=P1_PEAK_BOUND if name == "P1" else None)
            m[f"{name}_first_peak_10ms"] = averaged_peak_metric(
                (ts, ps, es["impact_time"]), (te, pe, ee["impact_time"]), IMPACT_WINDOW, PEAK_AVERAGE_S * s,
                "p/(rho g H)", f"{where}: largest {1000 * PEAK_AVERAGE_S:g} ms running mean of p/(rho g H) centred "
                f"within {IMPACT_WINDOW} of t sqrt(g/H) after the impact time")
            js, je = self._impulse(ts, ps, es["impact_time"]), self._impulse(te, pe, ee["impact_time"])
            m[f"{name}_impulse"] = metric(js, "p/(rho g H) x t sqrt(g/H)", f"{where}: integral of p/(rho g H) over "
                                          f"t sqrt(g/H) from the impact time to {IMPACT_WINDOW} after it (trapezoids; "
                                          "less sensitive to the sampling and to acoustic spikes than the peak)",
                                          reference=je, relative=True)
            t_hi = min(7.0, ts[-1] if len(ts) else 0.0)
            bins, smooth = ROUGH_BIN_S * s, ROUGH_SMOOTH_S * s
            m[f"{name}_roughness"] = metric(
                M.roughness(ts, ps, 2.0, t_hi, bins, smooth), "p/(rho g H)",
                f"{where}: RMS over 2 <= t sqrt(g/H) <= {t_hi:.3g} of the record averaged in {1000 * ROUGH_BIN_S:g} ms "
                f"bins about its own {1000 * ROUGH_SMOOTH_S:g} ms running mean (how spiky the load is; both records "
                "alike; information only)", reference=M.roughness(te, pe, 2.0, t_hi, bins, smooth), relative=True)
            if math.isfinite(es["impact_time"]):
                hit = (ts >= es["impact_time"]) & (ts <= es["impact_time"] + IMPACT_WINDOW)
                m[f"{name}_zero_fraction"] = metric(
                    float(np.mean(ps[hit] == 0.0)) if hit.any() else float("nan"), "1",
                    f"{where}: fraction of the samples within {IMPACT_WINDOW} of t sqrt(g/H) after the impact that "
                    "read exactly 0 (the sensor's water flagged as free surface; information only)")
            ws, we = M.window_stats(ts, ps, 3.0, t_hi), M.window_stats(te, pe, 3.0, t_hi)
            m[f"{name}_mean_3_7"] = metric(ws["mean"], "p/(rho g H)", f"{where}: mean p/(rho g H) over "
                                           f"3 <= t sqrt(g/H) <= {t_hi:.3g} (the run-up load after the first impact)",
                                           reference=we["mean"])
        for name, files in LOB_LEVEL.items():
            if name not in rd.probes:
                continue
            hs = rd.probes[name] / H
            xs, ys = [], []
            for f in files:
                te, he = _two_cols(f)
                xs.append(te)
                ys.append(he)
            e = M.curve_error(ts, hs, np.concatenate(xs), np.concatenate(ys))
            m[f"{name}_rms"] = curve_metric(e["rms"], "h/H", f"gauge {name}: RMS of h_sim/H - h_exp/H at the "
                                            f"experiment's samples within the run ({e['n_points']} points, "
                                            f"{len(files)} experimental series)")
            m[f"{name}_bias"] = curve_metric(e["bias"], "h/H", f"gauge {name}: mean of h_sim/H - h_exp/H (same points)")
            if len(files) == 2:
                spread = M.curve_error(xs[0], ys[0], xs[1], ys[1])
                m[f"{name}_exp_spread"] = metric(spread["rms"], "h/H", f"gauge {name}: RMS difference between the two "
                                                 "experimental series (the experiment's own scatter)")
        return m

    @staticmethod
    def _impulse(t, p, t0):
        if not math.isfinite(t0):
            return float("nan")
        sel = (t >= t0) & (t <= t0 + IMPACT_WINDOW)
        if sel.sum() < 2 or t[sel][-1] < t0 + 0.99 * IMPACT_WINDOW:  # the run ends inside the window
            return float("nan")
        return float(np.trapezoid(p[sel], t[sel]))

    def overlay(self, runs, folder):
        plt = _plt()
        out = []
        fig, axes = plt.subplots(2, 2, figsize=(10, 7), dpi=110)
        for ax, (name, f) in zip(axes.ravel(), LOB_PRESSURE.items()):
            te, pe = _two_cols(f)
            ax.plot(te, pe, color="k", lw=0.5, label="experiment (one realisation, 20 kHz)")
            for label, rd in runs:
                if name in rd.probes:
                    H, g, rho, s = _lob_scales(rd.case)
                    ax.plot(rd.probes["t"] * s, rd.probes[name] / (rho * g * H), lw=0.8, label=label)
            ax.set_xlim(1.5, 7.2)
            ax.set_title(name)
            ax.set_xlabel("t sqrt(g/H)")
            ax.set_ylabel("p / (rho g H)")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle("Lobovsky et al. 2014, H = 300 mm: pressure on the downstream wall")
        _save(fig, folder / "pressure.png")
        out.append(("Wall pressure P1-P4 against the experiment", "pressure.png"))
        fig, axes = plt.subplots(2, 2, figsize=(10, 7), dpi=110)
        for ax, (name, files) in zip(axes.ravel(), LOB_LEVEL.items()):
            for k, f in enumerate(files):
                te, he = _two_cols(f)
                ax.plot(te, he, color="k", lw=0.8, ls=("-", "--")[k], label=f"experiment {f.split('_')[-2]}")
            for label, rd in runs:
                if name in rd.probes:
                    H, g, rho, s = _lob_scales(rd.case)
                    ax.plot(rd.probes["t"] * s, rd.probes[name] / H, lw=0.9, label=label)
            ax.set_title(name)
            ax.set_xlabel("t sqrt(g/H)")
            ax.set_ylabel("h / H")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle("Lobovsky et al. 2014, H = 300 mm: water levels")
        _save(fig, folder / "levels.png")
        out.append(("Water levels H1-H4 against the experiment", "levels.png"))
        return out


# -- hydrostatic ------------------------------------------------------------------------------
class Hydrostatic(Validator):
    name = "hydrostatic"
    title = "Hydrostatic tank: p_A and the pressure field against rho g h"
    key_metrics = ("p_A_mean_Pa", "p_A_std_Pa", "p_A_peak_to_peak_Pa")
    n_profile = 13

    def window(self, rd):
        t_end = float(rd.probes["t"][-1]) if len(rd.probes["t"]) else 0.0
        return min(1.0, t_end / 3.0), t_end

    def theory(self, rd):
        _, h, g, rho = _column(rd.case)
        return h, g, rho

    def profiles(self, rd):
        """Time-averaged probe profiles (depth at mid-tank, along the bottom) over the VTU frames
        in the window, and the fluid particles of the last such frame; None without VTU output."""
        t0, t1 = self.window(rd)
        frames = [(t, p) for t, p in rd.frames() if t0 - 1e-9 <= t <= t1 + 1e-9]
        if not frames:
            return None
        h, g, rho = self.theory(rd)
        case = rd.case
        l0 = case.resolution.l0
        L = case.geometry.tank[0]
        ys = np.linspace(0.0, h, self.n_profile)
        xs = np.linspace(0.0, L, self.n_profile)
        def probe(pt):
            return PressureProbe("p", pt, case.kernel.radius_gradient * l0, l0, rho, case.fluid.gravity)

        depth = [probe([0.5 * L, y]) for y in ys]
        bottom = [probe([x, 0.0]) for x in xs]
        pd, pb = np.zeros(len(ys)), np.zeros(len(xs))
        for _, path in frames:
            fr = rd.frame(path)
            pd += [pr.sample(fr) for pr in depth]
            pb += [pr.sample(fr) for pr in bottom]
        last = rd.frame(frames[-1][1])
        fl = last.kind == FLUID
        return {"y": ys, "p_depth": pd / len(frames), "x": xs, "p_bottom": pb / len(frames), "n_frames": len(frames),
                "window": (frames[0][0], frames[-1][0]), "particles_y": last.x[fl, -1],
                "particles_p": last.pressure[fl], "t_last": frames[-1][0]}

    def metrics(self, rd):
        h, g, rho = self.theory(rd)
        t0, t1 = self.window(rd)
        th = rho * g * h
        w = M.window_stats(rd.probes["t"], rd.probes["p_A"], t0, t1)
        span = f"over {t0:.3g} <= t <= {t1:.3g} s ({w['n_samples']} samples)"
        m = {"p_A_mean_Pa": metric(w["mean"], "Pa", f"mean of p_A (bottom centre) {span}; reference rho g h with h the "
                                   "initial depth", reference=th, relative=True, bound=P_A_BOUND),
             "p_A_std_Pa": metric(w["std"], "Pa",
                                  f"standard deviation of p_A {span} (the oscillation, report's Graphics 1-2)"),
             "p_A_peak_to_peak_Pa": metric(w["peak_to_peak"], "Pa", f"max - min of p_A {span}")}
        prof = self.profiles(rd)
        if prof is not None:
            nf = f"{prof['n_frames']} VTU frames, {prof['window'][0]:.3g}-{prof['window'][1]:.3g} s"
            ed = (prof["p_depth"] - rho * g * (h - prof["y"])) / th
            eb = (prof["p_bottom"] - th) / th
            ep = (prof["particles_p"] - rho * g * (h - prof["particles_y"])) / th
            m["profile_depth_rms"] = metric(float(np.sqrt(np.mean(ed**2))), "1",
                                            f"RMS over {self.n_profile} pressure probes from the bottom to the initial "
                                            "surface at mid-tank of (p - rho g (h - y)) / (rho g h), "
                                            f"time-averaged over {nf}")
            m["profile_bottom_rms"] = metric(float(np.sqrt(np.mean(eb**2))), "1",
                                             f"RMS over {self.n_profile} pressure probes along the bottom, wall to "
                                             f"wall, of (p - rho g h) / (rho g h), averaged over {nf}")
            m["particles_rms"] = metric(float(np.sqrt(np.mean(ep**2))), "1",
                                        "RMS over the fluid particles of the last frame "
                                        f"(t = {prof['t_last']:.3g} s) of (P_i - rho g (h - y_i)) / (rho g h) "
                                        "(report's Graphic 3)")
        return m

    def plots(self, rd, folder):
        out = self.overlay([("simulation", rd)], folder)
        prof = self.profiles(rd)
        if prof is None:
            return out
        h, g, rho = self.theory(rd)
        plt = _plt()
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), dpi=110)
        ax = axes[0]
        ax.plot(h - prof["particles_y"], prof["particles_p"], ".", ms=2.5, color="tab:blue",
                label=f"fluid particles, t = {prof['t_last']:.3g} s")
        ax.plot(h - prof["y"], prof["p_depth"], "o", mfc="none", color="tab:red",
                label="probes at mid-tank (time average)")
        dd = np.linspace(0, h, 2)
        ax.plot(dd, rho * g * dd, color="tab:green", lw=1.5, label="theory rho g (h - y)")
        ax.set_xlabel("depth h - y (m)")
        ax.set_ylabel("pressure (Pa)")
        ax.set_title("Pressure with depth (report's Graphic 3)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax = axes[1]
        ax.plot(prof["x"], prof["p_bottom"], "o-", color="tab:red", label="probes on the bottom (time average)")
        ax.axhline(rho * g * h, color="tab:green", lw=1.5, label="theory rho g h")
        ax.set_ylim(0.8 * rho * g * h, 1.1 * rho * g * h)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("pressure (Pa)")
        ax.set_title("Pressure along the bottom")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        _save(fig, folder / "profiles.png")
        out.append(("Pressure field against the theory (Graphic 3) and along the bottom", "profiles.png"))
        return out

    def overlay(self, runs, folder):
        h, g, rho = self.theory(runs[0][1])
        th = rho * g * h
        return [_time_plot(runs, folder, "p_A", "p_A.png", "p_A at the bottom centre (report's Graphic 1)", theory=th),
                _time_plot(runs, folder, "p_A", "p_A_zoom.png", "p_A, another scale (report's Graphic 2)", theory=th,
                           ylim=(0.85 * th, 1.1 * th))]
