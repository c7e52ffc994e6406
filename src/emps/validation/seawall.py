"""Validation of ``seawall3d``: a dam-break bore on a sea wall read from a mesh file, and the load on it.

There is no experiment of this geometry, so the run is compared with theory only, where theory
holds: **the still water's load before the bore comes**. Still water of depth d0 (the lowest fluid
entry's top, as re-meshed) stands against the wall's seaward face at the start; until the bore
reaches the wall its load is hydrostatic, ``F = -rho g \\int (d0 - z) n dA`` over the wet seaward
faces (``still_water_load``: the placed mesh's triangles facing -x, clipped at z = d0; exact for
plane faces, so Fx is ``rho g d0^2 w / 2`` for a face the width w of the wall). The figure is the
mean over a window that starts at ``T_START`` = 0.1 s and ends when the gauge ``H3`` in front of
the toe has risen by l0/2 above d0 (the bore's front coming): the summation density starts the
still water at P = 0 and it takes a few acoustic periods 4 d0 / c (0.014 s at the case's
defaults) to carry its weight, and the water settles into the staircase of the sloped face's wall
particles in the first steps (docs/geometry.md, "Limitations"; with the hydrostatic start of the
continuity density the face carries 67 % of the push at t = 0 for that reason, measured at
l0 = 0.015 m); 0.1 s is seven such periods. The E-MPS pressure of still water fluctuates by
tens of per cent from sample to sample, so the mean over the window is the figure.

Bound: Fx within 10 % of the theory, a sanity bound rather than a precision figure: six rows of
water stand against the face at the default l0 and the free-surface row carries no pressure (in
still water alone, the reservoir left out, the case's Fx, Fz and My settle 8 % short over 1-2 s),
while a part summed wrong (a missing or doubled layer of wall particles, a face taken as another
part) misses by tens of per cent. Measured (docs/validation.md, "seawall3d"): -3.3 % at the default
l0 = 0.015 m, -5.0 % at 0.0125 m and at 0.01 m; with 4-5 rows (l0 = 0.018-0.0225 m) -17 to
-37 %, where the still water has not settled from the start-up within the window: the check
fails there, as it should. Fz has no bound: the weight of the water over the 45-degree face depends on how the
water fills the staircase of the face's wall particles (the first fluid layer lies l0/2 to 1.5 l0
in front of the face) and on how far it has settled into it when the bore comes: measured -6.0 %
at l0 = 0.015 m, -11.5 % at 0.0125 m, -14.4 % at 0.01 m (still rising through the window there),
about -50 % at 4-5 rows.

The surge's load is then described, without a reference (information only): the largest Fx, its
time and its largest 10 ms running mean (the peak at the time resolution at which the weakly
compressible model's impact load is repeatable, docs/validation.md, "Impact peaks"), the impact
time (Fx first reaching twice the still-water value) and the impulse over ``IMPULSE_WINDOW_S``
after it; the largest downward Fz, the largest overturning moment My about the case's moment
point (the landward heel at mid-width); the mirror symmetry y -> W - y of the case (Fy and Mx about
the mid-width vanish in exact arithmetic: what the run gives is roundoff grown by the flow); and
the water that went over the wall, from the last VTU frame.

The load once the water settles against the wall: in a run of ``END_MIN_S`` or longer (none for
the default run, 1.2 s, which ends while the bore's water still runs up and down in front of the
wall), the mean load over its last ``END_WINDOW_S`` (about one sloshing period) against the
hydrostatic load at the level the gauges in front of the wall read then (their mean), with that
level's spread between the gauges and its standard deviation in time, which say how settled the
water is (information only: at 6 s the water still sloshes, docs/validation.md).
"""

from __future__ import annotations

import math

import numpy as np

from emps.case.schema import CaseError
from emps.particles import FLUID
from emps.validation import metrics as M
from emps.validation.base import PEAK_AVERAGE_S, Validator, _plt, _save, metric

PART = "seawall"
GAUGE = "H3"  #: the level gauge in front of the toe that says when the bore comes
T_START = 0.1  #: s, the still-water window's start (module docstring)
STILL_BOUND = 0.10  #: the still-water load's bound (relative; module docstring)
IMPACT_FACTOR = 2.0  #: the impact: Fx first reaching this many times the still water's load
IMPULSE_WINDOW_S = 0.2  #: s, the impulse's window after the impact time
END_MIN_S = 4.0  #: s, the shortest run whose end is compared with the settled water's hydrostatics
#: s, the end window of such a run: about one period of the sloshing in front of the wall at the
#: defaults (2 L / sqrt(g h) = 1.7 s for L = 1.1 m, h = 0.165 m), so that its mean is the mean level's
END_WINDOW_S = 2.0


def _wall_entry(case):
    for w in case.geometry.walls:
        if w.name == PART:
            return w
    raise CaseError(f"case '{case.case.name}': no geometry.walls entry named '{PART}' "
                    "(the sea wall this validation loads)")


def still_level(case) -> float:
    """d0 (m): the top of the lowest fluid entry (a box's max or a flood's level), rounded to the
    tank's lattice as the fluid is laid (``geometry.fluid``)."""
    l0 = case.resolution.l0
    tops = [b.max[-1] if b.kind == "box" else b.level for b in case.geometry.fluid if b.kind in ("box", "flood")]
    if not tops:
        raise CaseError(f"case '{case.case.name}': no box or flood fluid entry gives the still water's level")
    return max(1, int(round(min(tops) / l0))) * l0


def _clip_below(tri: np.ndarray, level: float) -> list[np.ndarray]:
    """The part of the triangle ``tri [3, 3]`` with z <= level, as triangles."""
    poly = []
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        ina, inb = a[2] <= level, b[2] <= level
        if ina:
            poly.append(a)
        if ina != inb:
            s = (level - a[2]) / (b[2] - a[2])
            poly.append(a + s * (b - a))
    return [np.array([poly[0], poly[k], poly[k + 1]]) for k in range(1, len(poly) - 1)]


def still_water_load(tri: np.ndarray, level: float, rho: float, g: float, point) -> tuple[np.ndarray, np.ndarray]:
    """Force (N) and moment about ``point`` (N m) of still water at ``level`` on the faces of the
    triangles ``tri [m, 3, 3]`` (outward normals) that face -x, below the level:
    ``F = -\\int p n dA``, ``M = \\int (x - point) x (-p n) dA`` with ``p = rho g (level - z)``. Exact:
    p is linear over each clipped triangle, so ``\\int p dA = A mean(p_i)`` and
    ``\\int x p dA = A/12 (sum x_i p_i + sum x_i sum p_i)`` (products of barycentric coordinates)."""
    F, Mo = np.zeros(3), np.zeros(3)
    x0 = np.asarray(point, dtype=np.float64)
    for t in np.asarray(tri, dtype=np.float64):
        n = np.cross(t[1] - t[0], t[2] - t[0])
        if n[0] >= -1e-12 * np.linalg.norm(n):  # not facing the sea
            continue
        for c in _clip_below(t, level):
            cr = np.cross(c[1] - c[0], c[2] - c[0])
            area = 0.5 * np.linalg.norm(cr)
            if area == 0.0:
                continue
            u = cr / (2.0 * area)
            p = rho * g * (level - c[:, 2])
            F -= area * p.mean() * u
            xp = area / 12.0 * ((c - x0) * p[:, None]).sum(0) + area / 12.0 * (c - x0).sum(0) * p.sum()
            Mo -= np.cross(xp, u)
    return F, Mo


def _crossing_after(t, v, threshold, t0) -> float:
    sel = t >= t0
    return M.first_crossing(t[sel], v[sel], threshold) if sel.any() else float("nan")


def _mean(t, v, t0, t1):
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        return {"mean": float("nan"), "std": float("nan"), "n_samples": 0}
    return M.window_stats(t, v, t0, t1)


class SeaWall(Validator):
    name = "seawall3d"
    title = "Dam-break bore on a sea wall from a mesh (3D): the wall's load against the still water's hydrostatics"
    key_metrics = ("Fx_still_mean", "Fz_still_mean", "Fx_peak_10ms", "Fx_impulse", "My_peak_10ms")

    def theory(self, case) -> dict:
        """The still water's level, the placed wall and its hydrostatic load (force, moment about
        the case's moment point of the part)."""
        from emps.geometry.shapes import source_shape

        entry = _wall_entry(case)
        shape = source_shape(entry, 3, case.geometry.tank, "solid", name=PART)
        d0 = still_level(case)
        g = float(np.linalg.norm(case.fluid.gravity))
        point = case.output.moment_point_of(PART, 3)
        F, Mo = still_water_load(shape.pieces[0], d0, case.fluid.density, g, point)
        W = float(shape.hi[1] - shape.lo[1])
        return {"d0": d0, "F": F, "M": Mo, "point": point, "width": W, "x_land": float(shape.hi[0]),
                "x_toe": float(shape.lo[0]), "y_mid": 0.5 * float(shape.lo[1] + shape.hi[1]), "g": g,
                "tri": shape.pieces[0]}

    def _series(self, rd):
        f = rd.forces
        cols = [f"{PART}.{c}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        missing = [c for c in cols if c not in f]
        if missing:
            raise CaseError(f"run '{rd.run_dir}': forces.csv has no column {missing[0]} (the case's output.forces "
                            f"must include '{PART}')")
        return f["t"], {c.split(".")[-1]: f[c] for c in cols}

    def window(self, rd, th) -> tuple[float, float]:
        """The still-water window (module docstring): T_START to the bore's coming at the gauge."""
        t = rd.probes["t"]
        if GAUGE not in rd.probes:
            return T_START, float("nan")
        return T_START, _crossing_after(t, rd.probes[GAUGE], th["d0"] + 0.5 * rd.case.resolution.l0, T_START)

    def metrics(self, rd):
        th = self.theory(rd.case)
        t, s = self._series(rd)
        t0, t1 = self.window(rd, th)
        d0, W = th["d0"], th["width"]
        span = (f"over the still-water window {t0:g} s <= t <= {t1:.4g} s (until gauge {GAUGE} in front of the toe "
                f"rose by l0/2 above d0 = {d0:.4g} m)") if math.isfinite(t1) else \
            f"over the still-water window (none: gauge {GAUGE} never rose by l0/2 above d0 = {d0:.4g} m, or is missing)"
        ref = (f"reference: the hydrostatic load of still water at d0 = {d0:.4g} m on the placed mesh's seaward faces "
               "below it (exact integral over its triangles)")
        m = {}
        m["still_window_end"] = metric(t1, "s", f"end of the still-water window: the first time after {T_START:g} s "
                                       f"that gauge {GAUGE} reads d0 + l0/2")
        for comp, k, unit, bound in (("Fx", 0, "N", STILL_BOUND), ("Fz", 2, "N", None), ("My", 4, "N m", None)):
            w = _mean(t, s[comp], t0, t1)
            extra = {"Fx": f" = rho g d0^2 w / 2 (w = {W:.4g} m)",
                     "Fz": " (information only: it depends on the water in the face's staircase, module docstring)",
                     "My": f" (about {list(th['point'])}; information only: a difference of the face's push and "
                           "weight, sensitive to the centre of pressure)"}[comp]
            m[f"{comp}_still_mean"] = metric(
                w["mean"], unit,
                f"mean {comp} of the fluid on the sea wall {span}, {w['n_samples']} samples; {ref}{extra}",
                reference=th["F"][k] if comp != "My" else th["M"][1], relative=True, bound=bound)
        w = _mean(t, s["Fx"], t0, t1)
        m["Fx_still_std"] = metric(w["std"], "N", f"standard deviation of Fx {span} (the weakly compressible model's "
                                   "pressure noise in still water; information only)")
        after = t >= (t1 if math.isfinite(t1) else T_START)
        Fx_ref = th["F"][0]
        if after.any():
            ta, Fx = t[after], s["Fx"][after]
            k = int(np.argmax(Fx))
            m["Fx_peak"] = metric(Fx[k], "N", "largest Fx after the still-water window, as sampled at "
                                  "output.probe_interval (the weakly compressible model's acoustic spikes included)")
            m["Fx_peak_time"] = metric(ta[k], "s", "time of Fx_peak")
            m["Fx_peak_10ms"] = metric(M.averaged_peak(ta, Fx, ta[0], ta[-1] - ta[0], PEAK_AVERAGE_S), "N",
                                       f"largest {1000 * PEAK_AVERAGE_S:g} ms running mean of Fx after the still-water "
                                       "window (the peak at the time resolution at which the impact load is "
                                       "repeatable)")
            ti = _crossing_after(t, s["Fx"], IMPACT_FACTOR * Fx_ref, ta[0])
            m["Fx_impact_time"] = metric(ti, "s", f"first time after the still-water window that Fx reaches "
                                         f"{IMPACT_FACTOR:g} x the still water's theoretical load ({Fx_ref:.4g} N)")
            m["Fx_impulse"] = metric(_impulse(t, s["Fx"], ti, IMPULSE_WINDOW_S), "N s",
                                     f"integral of Fx over the {IMPULSE_WINDOW_S:g} s after Fx_impact_time "
                                     "(trapezoids; less sensitive to the sampling and to acoustic spikes than the "
                                     "peak)")
            kz = int(np.argmin(s["Fz"][after]))
            m["Fz_min"] = metric(s["Fz"][after][kz], "N", "most negative Fz (the water pressing the wall down) "
                                 "after the still-water window")
            My = s["My"][after]
            m["My_peak"] = metric(My.max(), "N m", f"largest My about {list(th['point'])} after the still-water window "
                                  "(> 0 tips the wall landward about that point)")
            m["My_peak_10ms"] = metric(M.averaged_peak(ta, My, ta[0], ta[-1] - ta[0], PEAK_AVERAGE_S), "N m",
                                       f"largest {1000 * PEAK_AVERAGE_S:g} ms running mean of My after the window")
        big_F = np.abs(s["Fx"]).max() if len(t) else float("nan")
        Mx_mid = s["Mx"] + (th["point"][1] - th["y_mid"]) * s["Fz"]  # M about the point moved to mid-width
        m["Fy_symmetry"] = metric(np.abs(s["Fy"]).max() / big_F, "1", "largest |Fy| / largest |Fx| over the run: 0 by "
                                  "the case's mirror symmetry y -> W - y; what remains is roundoff grown by the flow "
                                  "(information only)")
        m["Mx_symmetry"] = metric(np.abs(Mx_mid).max() / np.abs(s["My"]).max(), "1", "largest |Mx| about the wall's "
                                  "mid-width / largest |My|: 0 by the same symmetry (information only)")
        m.update(self._end(rd, th, t, s))
        m.update(self._overtopping(rd, th))
        return m

    def _end(self, rd, th, t, s) -> dict:
        """The settled water's load (module docstring): only for a run of END_MIN_S or more."""
        if not len(t) or t[-1] < END_MIN_S:
            return {}
        t0, t1 = t[-1] - END_WINDOW_S, t[-1]
        front = [p.name for p in rd.case.probes
                 if p.kind == "level" and p.point[0] < th["x_toe"] and p.name in rd.probes]
        if not front:
            return {}
        sel = (rd.probes["t"] >= t0) & (rd.probes["t"] <= t1)
        levels = np.array([rd.probes[n][sel] for n in front])
        h = float(levels.mean())
        F, Mo = still_water_load(th["tri"], h, rd.case.fluid.density, th["g"], th["point"])
        span = f"over the run's last {END_WINDOW_S:g} s ({t0:.4g}-{t1:.4g} s)"
        gauges = ", ".join(front)
        m = {"end_level": metric(h, "m", f"mean level of the gauges in front of the wall ({gauges}) {span}"),
             "end_level_spread": metric(float(np.ptp(levels.mean(axis=1))), "m", f"largest difference between those "
                                        f"gauges' mean levels {span} (0 for water at rest)"),
             "end_level_std": metric(float(levels.mean(axis=0).std()), "m", f"standard deviation in time of their mean "
                                     f"level {span} (0 for water at rest)")}
        ref = "reference: the hydrostatic load of still water at end_level on the placed mesh's seaward faces below it"
        for comp, k in (("Fx", 0), ("Fz", 2)):
            w = M.window_stats(t, s[comp], t0, t1)
            m[f"{comp}_end_mean"] = metric(w["mean"], "N", f"mean {comp} on the sea wall {span}; {ref} (information "
                                           "only: how settled the water is is in end_level_spread and end_level_std)",
                                           reference=F[k], relative=True)
        return m

    def _overtopping(self, rd, th) -> dict:
        frames = rd.frames()
        if not frames:
            return {}
        tl, path = frames[-1]
        fr = rd.frame(path)
        l0 = rd.case.resolution.l0
        n = int(np.sum((fr.kind == FLUID) & (fr.x[:, 0] > th["x_land"])))
        return {"overtopping_volume": metric(n * l0**3, "m^3", "water landward of the sea wall "
                                             f"(x > {th['x_land']:.4g} m) in the last VTU frame (t = {tl:.4g} s): "
                                             "fluid particles there x l0^3 "
                                             f"({n} particles; information only)")}

    def overlay(self, runs, folder):
        plt = _plt()
        out = []
        th = self.theory(runs[0][1].case)
        fig, axes = plt.subplots(3, 1, figsize=(8, 9), dpi=100, sharex=True)
        for ax, comp, k in ((axes[0], "Fx", 0), (axes[1], "Fz", 2)):
            for label, rd in runs:
                t, s = self._series(rd)
                ax.plot(t, s[comp], lw=0.7, label=label)
            ax.axhline(th["F"][k], color="k", ls="--", lw=1, label="still water, theory")
            ax.set_ylabel(f"{comp} (N)")
            ax.grid(alpha=0.3)
        for label, rd in runs:
            t, s = self._series(rd)
            axes[2].plot(t, s["My"], lw=0.7, label=label)
        axes[2].axhline(th["M"][1], color="k", ls="--", lw=1, label="still water, theory")
        axes[2].set_ylabel("My about the heel (N m)")
        axes[2].set_xlabel("t (s)")
        axes[2].grid(alpha=0.3)
        t0, t1 = self.window(runs[0][1], th)
        if math.isfinite(t1):
            for ax in axes:
                ax.axvspan(t0, t1, color="0.85", zorder=0)
        axes[0].legend(fontsize=7)
        fig.suptitle("Load of the water on the sea wall (grey: the still-water window)")
        _save(fig, folder / "forces.png")
        out.append(("Force and overturning moment on the sea wall", "forces.png"))
        fig, ax = plt.subplots(figsize=(8, 3.6), dpi=100)
        for label, rd in runs:
            for name in ("H1", "H2", "H3", "H4"):
                if name in rd.probes:
                    ax.plot(rd.probes["t"], rd.probes[name], lw=0.8, label=f"{name} {label}" if len(runs) > 1 else name)
        ax.axhline(th["d0"], color="k", ls=":", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("water level (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        _save(fig, folder / "levels.png")
        out.append(("Water levels H1-H4", "levels.png"))
        return out


def _impulse(t, v, t0, width):
    if not math.isfinite(t0) or t[-1] < t0 + width:  # no impact, or the run ends inside the window
        return float("nan")
    sel = (t >= t0) & (t <= t0 + width)
    return float(np.trapezoid(v[sel], t[sel])) if sel.sum() >= 2 else float("nan")
