"""Validation of the wave cases: regular waves of a piston wavemaker (``wavemaker``) against linear
wavemaker theory, and a solitary wave's run-up on a plane beach (``solitary_runup``) against
Synolakis (1987). The theory is in ``validation/waves.py``; the choice of each case's parameters is
in docs/validation.md.

``wavemaker``: the piston ``[[motion]]`` (kind ``piston``) of the paddle, a box obstacle with the
water on its +x side, makes regular waves of the paddle's period T with the height H = S (H/S)(kh)
of Dean & Dalrymple's piston transfer function, k from the dispersion relation at the still depth h
(the top of the initial fluid). Each level probe (wave gauge, x from the paddle's front face) is
analysed over its steady window: from one period after the end of the amplitude ramp has reached
it at the group speed (``start + ramp + (x - x_p) / c_g + T``) to the time the first waves, reflected
at the far end of the flume (the beach's shoreline or the tank's end wall), could be back there at
the group speed (``start + (2 x_r - x_p - x) / c_g``), or T/2 before the run's end. Each record is
first low-passed at 4/T (``waves.lowpass``: the wave and its second harmonic pass, the level
probe's particle noise does not). The wave height and period at a gauge are the means of the zero
up-crossing analysis over its window. The waves lose height on their way along the flume (the
method's numerical damping), so the height the paddle makes, the one linear wavemaker theory
predicts, is the gauges' heights fitted as ``H0 exp(-alpha x)`` (x from the paddle's face) and read
at x = 0 (``waves.decay_fit``): ``height_at_paddle_m`` carries the bound, ``damping_per_m`` is
alpha, and ``height_m`` the gauges' mean height as measured. The wavelength is from the phase lag
of the fitted first harmonic between the first and the last gauge (which must be less than a
wavelength apart), and, separately, from the dispersion relation at the measured period.

``solitary_runup``: the solitary ``[[motion]]`` of the paddle (Goring's piston, height H, depth d),
the level probes on the flat part of the flume (x before the beach's toe), and a ``runup`` probe on
the beach. The records are low-passed at 10 k c / (2 pi) (the crest passes to 1e-4). At each flat
gauge the crest (a sech^2 fitted to the pulse around the low-passed record's highest level) gives the
local wave height (crest level minus d) and its arrival time; the celerity is the least-squares
slope of the gauges' positions against their arrival times, compared with sqrt(g (d + H)) of the
mean measured height. The run-up R is the largest reading of the runup probe; it is compared with
Synolakis' law at the incident height measured by the flat gauge nearest the toe (the law's H is
the wave's height over the constant depth before the beach), and, for information, at the
paddle's target height.
"""

from __future__ import annotations

import math

import numpy as np

from emps.errors import CaseError
from emps.validation import waves as W
from emps.validation.base import Validator, _plt, _save, metric
from emps.validation.rundata import RunData

#: wavemaker: the wave height the paddle makes (the gauges' heights carried back to the paddle's face
#: along their exponential decay, ``waves.decay_fit``) within 10 % of linear theory (the issue's
#: figure; second-order effects at H/L = 0.02 change the crest-to-trough height by less than 1 %)
HEIGHT_BOUND = 0.10
#: the level records are low-passed (``waves.lowpass``) at this many times the wave's frequency
#: (wavemaker: 4/T keeps the wave and its second harmonic, 0.8 % off on the latter; solitary: 10 k
#: c / (2 pi) keeps the crest to 1e-4), which removes the level probe's particle noise (steps of a
#: fraction of l0 between probe rows, which would make spurious zero crossings and raise maxima)
WAVE_CUTOFF_HARMONICS = 4.0
SOLITARY_CUTOFF = 10.0
#: wavemaker: wave period within 2 % of the paddle's (a linear system answers at its forcing
#: frequency; the zero crossings are interpolated between probe rows 5 ms apart, 0.4 % of T)
PERIOD_BOUND = 0.02
#: solitary_runup: run-up within 15 % of Synolakis' law (the issue's figure; the probe's O(l0)
#: waterline is 0.3-0.5 l0 vertically, 4-6 % of R at the shipped l0: docs/validation.md)
RUNUP_BOUND = 0.15


# -- what the case says -------------------------------------------------------------------------
def _get(entry, key, default=None):
    v = entry.get(key, default) if isinstance(entry, dict) else getattr(entry, key, default)
    return default if v is None else v


def motion_of(case, kind: str):
    """The case's first ``[[motion]]`` entry of ``kind`` (None without one)."""
    for m in getattr(case, "motion", None) or []:
        if _get(m, "kind") == kind:
            return m
    return None


def still_depth(case) -> float:
    """The still-water depth (m): the top of the initial fluid (``outputs.probes.still_level``)."""
    from emps.outputs.probes import still_level

    return still_level(case)


def gravity(case) -> float:
    return float(np.linalg.norm(case.fluid.gravity))


def paddle_face(case, part: str, direction) -> float:
    """x (m) of the paddle's face towards the water: the box obstacle ``part`` as re-meshed (its +x
    face for a motion along +x, its -x face along -x)."""
    from emps.geometry.obstacles import obstacle_boxes

    for ob, box in zip(case.geometry.obstacles, obstacle_boxes(case)):
        if ob.name == part:
            return float(box.hi[0] if direction[0] >= 0 else box.lo[0])
    raise CaseError(f"key 'motion.0.part': no box obstacle named {part!r}: the wave validations need the paddle as "
                    "a box obstacle")


def level_gauges(case) -> list[tuple[str, float]]:
    """(name, x) of the case's level probes, by x."""
    return sorted(((p.name, float(p.point[0])) for p in case.probes if p.kind == "level"), key=lambda g: g[1])


def beach(case):
    """(the slope's frame (``outputs.probes.slope_frame``), cot beta, the name of its runup probe or
    None) of the case's first slope wall; None without one."""
    from emps.outputs.probes import runup_frame

    slopes = [w for w in case.geometry.walls if w.kind == "slope"]
    if not slopes:
        return None
    w = slopes[0]
    frame = runup_frame(case, w.name)
    t = frame[0]
    probe = next((p.name for p in case.probes if p.kind == "runup" and p.wall == w.name), None)
    return frame, abs(t[0] / t[1]), probe


def shoreline_x(case, depth: float) -> float:
    """x (m) where the still water meets the beach (the tank's right end without one)."""
    b = beach(case)
    if b is None:
        return float(case.geometry.tank[0])
    (t, _, p), _, _ = b
    return float(p[0] + depth / t[1] * t[0])


def ramp_envelope(tau, ramp: float):
    """The half-cosine ramp of the piston amplitude: 0 before tau = 0, 1 after ``ramp``."""
    tau = np.asarray(tau, float)
    if ramp <= 0:
        return (tau >= 0).astype(float)
    rising = 0.5 * (1.0 - np.cos(np.pi * np.clip(tau, 0, ramp) / ramp))
    return np.where(tau <= 0, 0.0, np.where(tau >= ramp, 1.0, rising))


# -- wavemaker ----------------------------------------------------------------------------------
class _SetupValidator(Validator):
    """A validator whose ``setup`` reads from the case what the metrics need, raising CaseError
    where it is missing: ``check`` runs it on the case alone, before the run."""

    def check(self, case) -> None:
        self.setup(RunData(None, case, {}, {"t": np.zeros(1)}))


class WaveMaker(_SetupValidator):
    name = "wavemaker"
    title = "Regular waves of a piston wavemaker against linear wavemaker theory (Dean & Dalrymple)"
    key_metrics = ("height_at_paddle_m", "damping_per_m", "period_s", "wavelength_phase_m")

    def setup(self, rd: RunData) -> dict:
        case = rd.case
        m = motion_of(case, "piston")
        if m is None:
            raise CaseError("key 'motion': the wavemaker validation needs a [[motion]] of kind piston")
        g, h = gravity(case), still_depth(case)
        S, T = float(_get(m, "stroke")), float(_get(m, "period"))
        ramp = float(_get(m, "ramp", T))
        start = float(_get(m, "start", 0.0))
        direction = list(_get(m, "direction", [1.0, 0.0]))
        omega = 2 * math.pi / T
        k = W.wavenumber(omega, h, g)
        kh = k * h
        H = S * W.piston_height_ratio(kh)
        L = 2 * math.pi / k
        cg = W.group_speed(k, h, g)
        xp = paddle_face(case, _get(m, "part"), direction)
        xr = shoreline_x(case, h)
        t_end = float(rd.probes["t"][-1]) if len(rd.probes.get("t", [])) else 0.0
        gauges = []
        for name, x in level_gauges(case):
            t0 = start + ramp + (x - xp) / cg + T
            t1 = min(start + (2 * xr - xp - x) / cg, t_end - 0.5 * T)  # (the low-pass's end effects: T/2)
            gauges.append({"name": name, "x": x, "t0": t0, "t1": t1})
        return {"g": g, "h": h, "S": S, "T": T, "ramp": ramp, "start": start, "k": k, "kh": kh, "H": H, "L": L,
                "cg": cg, "c": omega / k, "xp": xp, "xr": xr, "gauges": gauges}

    def metrics(self, rd):
        s = self.setup(rd)
        t = rd.probes["t"]
        m = {"kh": metric(s["kh"], "1", f"k h of the paddle's period T = {s['T']:g} s at the still depth "
                          f"h = {s['h']:.4g} m (linear dispersion relation)"),
             "theory_height_m": metric(s["H"], "m", f"H = S (H/S)(kh), S = {s['S']:g} m: the piston transfer function "
                                       "2 (cosh 2kh - 1) / (sinh 2kh + 2kh) (Dean & Dalrymple)"),
             "steepness": metric(s["H"] / s["L"], "1", f"H/L of the theory's wave (L = {s['L']:.4g} m)"),
             "ursell": metric(W.ursell(s["H"], s["L"], s["h"]), "1", "Ursell number H L^2 / h^3 of the theory's wave")}
        heights, periods, fits, dist = [], [], [], []
        for gg in s["gauges"]:
            eta = self.filtered(rd, s, gg["name"])
            z = W.zero_crossing(t, eta, gg["t0"], gg["t1"])
            f = W.harmonic_fit(t, eta, 1.0 / s["T"], gg["t0"], gg["t1"])
            where = (f"gauge {gg['name']} at x = {gg['x']:g} m ({gg['x'] - s['xp']:.3g} m from the paddle's face), "
                     f"{gg['t0']:.3g} <= t <= {gg['t1']:.3g} s, {z['n_waves']} waves")
            n = gg["name"]
            m[f"{n}_height_m"] = metric(z["H"], "m", f"{where}: mean zero up-crossing wave height (crest to trough)",
                                        reference=s["H"], relative=True)
            m[f"{n}_period_s"] = metric(z["T"], "s", f"{where}: mean zero up-crossing period",
                                        reference=s["T"], relative=True)
            m[f"{n}_height_harmonic_m"] = metric(2 * f["amplitude"], "m", f"{where}: twice the amplitude of the first "
                                                 "harmonic fitted at the paddle's frequency",
                                                 reference=s["H"], relative=True)
            m[f"{n}_height_std_m"] = metric(z["H_std"], "m",
                                            f"{where}: standard deviation of the zero up-crossing heights")
            m[f"{n}_n_waves"] = metric(z["n_waves"], "1", f"{where}: complete waves in the window")
            if z["n_waves"] >= 1:
                heights.append(z["H"])
                periods.append(z["T"])
                dist.append(gg["x"] - s["xp"])
            fits.append(f)
        span = f"over the {len(heights)} gauges with at least one complete wave in their steady window"
        H0, alpha = W.decay_fit(dist, heights)
        m["height_at_paddle_m"] = metric(H0, "m", "the wave height the paddle makes: the gauges' mean zero "
                                         "up-crossing heights fitted as H0 exp(-alpha x), x from the paddle's face, "
                                         f"{span}; reference: linear piston theory", reference=s["H"], relative=True,
                                         bound=HEIGHT_BOUND)
        m["damping_per_m"] = metric(alpha, "1/m", "alpha of that fit: the waves' decay along the flume (the method's "
                                    "numerical damping of the propagation)")
        m["height_m"] = metric(np.mean(heights) if heights else float("nan"), "m", f"mean wave height {span} (each "
                               "the mean zero up-crossing height, at the gauges: the paddle's height less the decay "
                               "on the way); reference: linear piston theory", reference=s["H"], relative=True)
        m["period_s"] = metric(np.mean(periods) if periods else float("nan"), "s", f"mean wave period {span}; "
                               "reference: the paddle's period", reference=s["T"], relative=True, bound=PERIOD_BOUND)
        m["height_ratio_H_over_S"] = metric(m["height_m"]["value"] / s["S"] if heights else float("nan"), "1",
                                            "measured H over the stroke S; reference: the piston transfer function "
                                            "at kh",
                                            reference=s["H"] / s["S"], relative=True)
        if len(s["gauges"]) >= 2:
            a, b = s["gauges"][0], s["gauges"][-1]
            fa, fb = fits[0], fits[-1]
            dx = b["x"] - a["x"]
            L_ph = W.wavelength_from_phases(fa["phase"], fb["phase"], dx) if dx < s["L"] else float("nan")
            t0, t1 = max(a["t0"], b["t0"]), min(a["t1"], b["t1"])
            fa2 = W.harmonic_fit(t, rd.probes[a["name"]] - s["h"], 1.0 / s["T"], t0, t1)
            fb2 = W.harmonic_fit(t, rd.probes[b["name"]] - s["h"], 1.0 / s["T"], t0, t1)
            L_ph = W.wavelength_from_phases(fa2["phase"], fb2["phase"], dx) if dx < s["L"] and t1 > t0 else float("nan")
            m["wavelength_phase_m"] = metric(L_ph, "m", "wavelength from the phase lag of the first harmonic "
                                             "(fitted at the paddle's frequency over "
                                             f"{t0:.3g} <= t <= {t1:.3g} s, the two gauges' common window) "
                                             f"between {a['name']} and {b['name']}, {dx:.3g} m apart: "
                                             "L = 2 pi dx / lag; reference: linear dispersion at the paddle's period",
                                             reference=s["L"], relative=True)
        if periods:
            m["wavelength_dispersion_m"] = metric(W.wavelength(float(np.mean(periods)), s["h"], s["g"]), "m",
                                                  "wavelength of the linear dispersion relation at the measured mean "
                                                  "period (checks the period, not the wave's speed)", reference=s["L"],
                                                  relative=True)
        return m

    @staticmethod
    def filtered(rd, s, name):
        """The level record of gauge ``name`` minus h, low-passed at WAVE_CUTOFF_HARMONICS / T."""
        return W.lowpass(rd.probes["t"], rd.probes[name] - s["h"], WAVE_CUTOFF_HARMONICS / s["T"])

    def overlay(self, runs, folder):
        plt = _plt()
        s0 = self.setup(runs[0][1])
        gauges = s0["gauges"]
        fig, axes = plt.subplots(len(gauges), 1, figsize=(9, 2.4 * len(gauges) + 0.6), dpi=110, squeeze=False)
        for ax, gg in zip(axes[:, 0], gauges):
            for label, rd in runs:
                s = self.setup(rd)
                if gg["name"] in rd.probes:
                    ax.plot(rd.probes["t"], (rd.probes[gg["name"]] - s["h"]) * 1000, lw=0.5, alpha=0.5,
                            label=f"{label} (raw)")
                    ax.plot(rd.probes["t"], self.filtered(rd, s, gg["name"]) * 1000, lw=1.0,
                            label=f"{label} (low-passed)")
            t = np.linspace(0, float(runs[0][1].probes["t"][-1]), 4000)
            tau = t - s0["start"]
            lag = (gg["x"] - s0["xp"]) / s0["cg"]
            phase = 2 * np.pi * tau / s0["T"] - s0["k"] * (gg["x"] - s0["xp"])
            th = s0["H"] / 2 * ramp_envelope(tau - lag, s0["ramp"]) * np.cos(phase)
            ax.plot(t, th * 1000, "k--", lw=0.8, label="linear theory (envelope carried at c_g)")
            ax.axvspan(gg["t0"], gg["t1"], color="0.9", zorder=0, label="analysis window")
            ax.set_ylabel(f"{gg['name']}: eta (mm)")
            ax.set_title(f"gauge {gg['name']}, x = {gg['x']:g} m", fontsize=9)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        axes[0, 0].legend(fontsize=7, ncol=3)
        fig.suptitle(f"Wave gauges against linear piston theory: T = {s0['T']:g} s, S = {s0['S']:g} m, "
                     f"h = {s0['h']:.3g} m, H = {1000 * s0['H']:.1f} mm", fontsize=10)
        _save(fig, folder / "gauges.png")
        out = [("Wave gauges against linear piston theory", "gauges.png")]
        # measured height at each gauge against the theory
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
        for label, rd in runs:
            s = self.setup(rd)
            mm = self.metrics(rd)
            xs = [gg["x"] for gg in s["gauges"]]
            ax.plot(xs, [mm[f"{gg['name']}_height_m"]["value"] or np.nan for gg in s["gauges"]], "o-",
                    label=f"{label}: zero crossing")
            ax.plot(xs, [mm[f"{gg['name']}_height_harmonic_m"]["value"] or np.nan for gg in s["gauges"]], "s:",
                    mfc="none", label=f"{label}: first harmonic")
            H0, alpha = mm["height_at_paddle_m"]["value"], mm["damping_per_m"]["value"]
            if H0 is not None and alpha is not None:
                xx = np.linspace(s["xp"], max(xs), 50)
                ax.plot(xx, H0 * np.exp(-alpha * (xx - s["xp"])), "-", lw=0.8, color="0.4",
                        label=f"{label}: fit H0 exp(-alpha x), alpha = {alpha:.3g} /m")
        ax.axhline(s0["H"], color="k", ls="--", lw=1, label="linear piston theory")
        ax.axhspan(s0["H"] * (1 - HEIGHT_BOUND), s0["H"] * (1 + HEIGHT_BOUND), color="0.92", zorder=0, label="bound")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("wave height H (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("Wave height along the flume")
        _save(fig, folder / "height.png")
        out.append(("Wave height along the flume against linear theory", "height.png"))
        return out


# -- solitary wave run-up -----------------------------------------------------------------------
class SolitaryRunup(_SetupValidator):
    name = "solitary_runup"
    title = "Solitary wave run-up on a plane beach against Synolakis (1987)"
    key_metrics = ("runup_m", "celerity_m_s", "incident_height_m")

    def setup(self, rd: RunData) -> dict:
        case = rd.case
        m = motion_of(case, "solitary")
        if m is None:
            raise CaseError("key 'motion': the solitary_runup validation needs a [[motion]] of kind solitary")
        b = beach(case)
        if b is None or b[2] is None:
            raise CaseError("key 'probes': the solitary_runup validation needs a slope wall and a runup probe on it")
        frame, cot, probe = b
        g, d = gravity(case), still_depth(case)
        H = float(_get(m, "height"))
        d_motion = float(_get(m, "depth", d))
        start = float(_get(m, "start", 0.0))
        direction = list(_get(m, "direction", [1.0, 0.0]))
        xp = paddle_face(case, _get(m, "part"), direction)
        toe = float(frame[2][0])
        xs = shoreline_x(case, d)
        T = W.goring_duration(H, d_motion, g)
        c = W.solitary_celerity(H, d, g)
        flat = [(n, x) for n, x in level_gauges(case) if xp < x < toe]
        return {"g": g, "d": d, "d_motion": d_motion, "H": H, "start": start, "xp": xp, "toe": toe, "shore": xs,
                "cot": cot, "T": T, "c": c, "k": W.solitary_k(H, d), "runup_probe": probe, "flat": flat}

    @staticmethod
    def filtered(rd, s, v):
        """A record ``v`` low-passed at SOLITARY_CUTOFF k c / (2 pi) (k, c of the target wave)."""
        return W.lowpass(rd.probes["t"], v, SOLITARY_CUTOFF * s["k"] * s["c"] / (2 * math.pi))

    def crests(self, rd, s):
        """(name, x, crest time, crest height above d) of each flat gauge: the highest level of the
        low-passed record from the start to halfway to the return of the wave reflected at the
        shoreline, then a sech^2 fitted to the record over two widths 1 / (k c) either side of it
        (``waves.fit_pulse``: the whole pulse, not one noisy sample)."""
        t = rd.probes["t"]
        out = []
        w = 1.0 / (s["k"] * s["c"])
        for name, x in s["flat"]:
            t_th = s["start"] + s["T"] / 2 + (x - s["xp"]) / s["c"]
            eta = rd.probes[name] - s["d"]
            tc, hc = W.crest_time(t, self.filtered(rd, s, eta), s["start"], t_th + (s["shore"] - x) / s["c"])
            if math.isfinite(tc):
                hc, tc, _ = W.fit_pulse(t, eta, tc, w)
            out.append((name, x, tc, hc))
        return out

    def metrics(self, rd):
        s = self.setup(rd)
        t = rd.probes["t"]
        lim = W.synolakis_breaking_limit(s["cot"])
        m = {"depth_m": metric(s["d"], "m", "still-water depth d (the top of the initial fluid)"),
             "cot_beta": metric(s["cot"], "1", "cot beta of the beach"),
             "target_H_over_d": metric(s["H"] / s["d"], "1", "the paddle's target H/d (Goring's piston; the motion's "
                                       f"depth {s['d_motion']:g} m)"),
             "breaking_limit_H_over_d": metric(lim, "1", "Synolakis' non-breaking limit 0.818 (cot beta)^(-10/9)"),
             "law_validity": metric(W.synolakis_validity(s["H"] / s["d"], s["cot"]), "1",
                                    "sqrt(H/d) / (0.288 tan beta) at the target H: the law's asymptotic condition "
                                    "asks >> 1")}
        cr = self.crests(rd, s)
        for name, x, tc, hc in cr:
            where = f"gauge {name} at x = {x:g} m ({x - s['xp']:.3g} m from the paddle's face)"
            m[f"{name}_height_m"] = metric(hc, "m", f"{where}: crest level minus d (a sech^2 fitted to the pulse "
                                           "before the reflected wave returns)", reference=s["H"], relative=True)
            m[f"{name}_crest_time_s"] = metric(tc, "s", f"{where}: time of the fitted crest; reference: "
                                               "Goring's target wave, its crest at the paddle's rest face at "
                                               "start + T/2, moving at sqrt(g (d + H))",
                                               reference=s["start"] + s["T"] / 2 + (x - s["xp"]) / s["c"])
        ok = [(x, tc, hc) for _, x, tc, hc in cr if math.isfinite(tc)]
        if len(ok) >= 2:
            xs, ts, hs = (np.array(v) for v in zip(*ok))
            cel = float(np.polyfit(ts, xs, 1)[0])
            Hm = float(np.mean(hs))
            c_target = W.solitary_celerity(s["H"], s["d"], s["g"])
            m["celerity_m_s"] = metric(cel, "m/s", f"least-squares slope of the {len(ok)} flat gauges' positions "
                                       "against their crest times; reference sqrt(g (d + H)) with H their mean crest "
                                       f"height {Hm:.4g} m (with the target H: {c_target:.4g} m/s)",
                                       reference=W.solitary_celerity(Hm, s["d"], s["g"]), relative=True)
            m["height_change_along_flume"] = metric(hs[-1] / hs[0] - 1.0, "1", "crest height at the last flat gauge "
                                                    "over the first's, minus 1 (the wave's decay along the flume)")
        if ok:
            H_inc = ok[-1][2]
            m["incident_height_m"] = metric(H_inc, "m", "crest height above d at the flat gauge nearest the toe "
                                            f"(x = {ok[-1][0]:g} m, {s['toe'] - ok[-1][0]:.3g} m before it): "
                                            "the H of the law",
                                            reference=s["H"], relative=True)
        else:
            H_inc = float("nan")
        raw = rd.probes[s["runup_probe"]]
        r = self.filtered(rd, s, raw)
        k = int(np.nanargmax(r)) if np.isfinite(r).any() else 0
        R = float(r[k]) if np.isfinite(r).any() else float("nan")
        R_law = s["d"] * W.synolakis_runup(H_inc / s["d"], s["cot"]) if math.isfinite(H_inc) else float("nan")
        m["runup_m"] = metric(R, "m", f"largest reading of the runup probe {s['runup_probe']!r} (the waterline's "
                              "elevation above still water, low-passed as the gauges, "
                              f"at t = {float(t[k]):.3g} s); reference: Synolakis (1987) R/d = 2.831 sqrt(cot beta) "
                              "(H/d)^(5/4) at the incident height (incident_height_m)",
                              reference=R_law, relative=True, bound=RUNUP_BOUND)
        m["runup_vs_target_m"] = metric(R, "m", "the run-up against Synolakis' law at the paddle's target H "
                                        "(information: includes the wave's generation and decay)",
                                        reference=s["d"] * W.synolakis_runup(s["H"] / s["d"], s["cot"]), relative=True)
        m["runup_raw_max_m"] = metric(float(np.nanmax(raw)) if np.isfinite(raw).any() else float("nan"), "m",
                                      "largest raw reading of the runup probe (not low-passed: a bead's step counts)")
        m["runup_at_rest_m"] = metric(float(raw[0]) if len(raw) else float("nan"), "m",
                                      "the runup probe's first reading, still water (the lattice's wedge at the "
                                      "shoreline reads a little below 0)")
        if math.isfinite(H_inc):
            m["incident_over_breaking_limit"] = metric(H_inc / s["d"] / lim, "1", "incident H/d over Synolakis' "
                                                       "non-breaking limit (below 1: the law applies)")
        return m

    def overlay(self, runs, folder):
        plt = _plt()
        s0 = self.setup(runs[0][1])
        out = []
        n = len(s0["flat"])
        fig, axes = plt.subplots(max(n, 1), 1, figsize=(8, 2.2 * max(n, 1) + 0.6), dpi=110, squeeze=False)
        for ax, (name, x) in zip(axes[:, 0], s0["flat"]):
            for label, rd in runs:
                s = self.setup(rd)
                if name in rd.probes:
                    ax.plot(rd.probes["t"], (rd.probes[name] - s["d"]) * 1000, lw=0.5, alpha=0.5,
                            label=f"{label} (raw)")
                    ax.plot(rd.probes["t"], self.filtered(rd, s, rd.probes[name] - s["d"]) * 1000, lw=1.0,
                            label=f"{label} (low-passed)")
            t = np.linspace(0, float(runs[0][1].probes["t"][-1]), 3000)
            th = W.solitary_eta(x, t, s0["H"], s0["d"], s0["g"], x0=s0["xp"], t0=s0["start"] + s0["T"] / 2)
            ax.plot(t, th * 1000, "k--", lw=0.8, label="Goring's target wave, sqrt(g (d + H))")
            ax.set_ylabel(f"{name}: eta (mm)")
            ax.set_title(f"gauge {name}, x = {x:g} m", fontsize=9)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("t (s)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"Solitary wave H = {1000 * s0['H']:.1f} mm over d = {s0['d']:.3g} m at the flat gauges",
                     fontsize=10)
        _save(fig, folder / "gauges.png")
        out.append(("Solitary wave at the gauges against the target wave", "gauges.png"))
        # run-up
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
        for label, rd in runs:
            s = self.setup(rd)
            ax.plot(rd.probes["t"], rd.probes[s["runup_probe"]] * 1000, lw=0.5, alpha=0.5, label=f"{label} (raw)")
            ax.plot(rd.probes["t"], self.filtered(rd, s, rd.probes[s["runup_probe"]]) * 1000, lw=1.0,
                    label=f"{label} (low-passed)")
            mm = self.metrics(rd)
            law = mm["runup_m"].get("reference")
            if law is not None:
                ax.axhline(law * 1000, ls="--", lw=1, color=ax.lines[-1].get_color(),
                           label=f"{label}: Synolakis at the measured incident H")
        ax.axhline(s0["d"] * W.synolakis_runup(s0["H"] / s0["d"], s0["cot"]) * 1000, color="k", ls=":", lw=1,
                   label="Synolakis at the target H")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("waterline above still water (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"Run-up on the 1:{s0['cot']:.3g} beach")
        _save(fig, folder / "runup.png")
        out.append(("Run-up against Synolakis (1987)", "runup.png"))
        # height along the flume
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
        for label, rd in runs:
            s = self.setup(rd)
            cr = self.crests(rd, s)
            ax.plot([x for _, x, _, _ in cr], [h * 1000 for _, _, _, h in cr], "o-", label=label)
        ax.axhline(s0["H"] * 1000, color="k", ls="--", lw=1, label="target H")
        ax.axvline(s0["toe"], color="0.6", lw=0.8, ls=":", label="toe of the beach")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("crest height above d (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("Wave height along the flume")
        _save(fig, folder / "height.png")
        out.append(("Wave height along the flume", "height.png"))
        return out
