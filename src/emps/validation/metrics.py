"""Error figures of a simulated series against a reference series: plain numpy, no I/O.

Every function takes arrays in whatever (consistent) units the caller uses, usually the
experiment's dimensionless ones, and returns plain floats so that results go straight into
``validation.json``. Simulated series are sampled on their own times; they are compared with a
reference by linear interpolation at the reference's abscissae, and only where the simulation
covers them (a reference point past the end of the run is not extrapolated).
"""

from __future__ import annotations

import math

import numpy as np


def curve_error(x_sim, y_sim, x_ref, y_ref) -> dict:
    """``y_sim`` interpolated at the reference abscissae ``x_ref`` inside the simulated range,
    minus ``y_ref``: RMS, largest absolute value, mean (bias) and the number of points.

    ``x_sim`` must be increasing. With no reference point inside the simulated range every
    figure is NaN and ``n_points`` is 0."""
    x_sim, y_sim = np.asarray(x_sim, float), np.asarray(y_sim, float)
    x_ref, y_ref = np.asarray(x_ref, float), np.asarray(y_ref, float)
    ok = np.isfinite(y_sim)
    x_sim, y_sim = x_sim[ok], y_sim[ok]
    if len(x_sim) == 0:
        sel = np.zeros(len(x_ref), bool)
    else:
        sel = (x_ref >= x_sim[0]) & (x_ref <= x_sim[-1])
    if not sel.any():
        nan = float("nan")
        return {"rms": nan, "max_abs": nan, "bias": nan, "n_points": 0, "x": [], "sim": [], "ref": []}
    at = np.interp(x_ref[sel], x_sim, y_sim)
    d = at - y_ref[sel]
    return {"rms": float(np.sqrt(np.mean(d**2))), "max_abs": float(np.abs(d).max()), "bias": float(d.mean()),
            "n_points": int(sel.sum()), "x": x_ref[sel].tolist(), "sim": at.tolist(), "ref": y_ref[sel].tolist()}


def first_crossing(t, v, threshold: float) -> float:
    """First time at which ``v`` reaches ``threshold``, linearly interpolated between the two
    samples around the crossing; NaN if it never does. A series that starts at or above the
    threshold crosses at ``t[0]``."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    above = np.nonzero(v >= threshold)[0]
    if len(above) == 0:
        return float("nan")
    i = int(above[0])
    if i == 0:
        return float(t[0])
    t0, t1, v0, v1 = t[i - 1], t[i], v[i - 1], v[i]
    return float(t0 + (threshold - v0) / (v1 - v0) * (t1 - t0))


def impact(t, p, threshold: float, window: float) -> dict:
    """Impact of a surge on a pressure sensor: ``impact_time``, the first crossing of
    ``threshold``; ``peak``, the largest value in ``[impact_time, impact_time + window]``, and
    ``peak_time``. All NaN when the threshold is never reached."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    ti = first_crossing(t, p, threshold)
    if math.isnan(ti):
        return {"impact_time": ti, "peak": float("nan"), "peak_time": float("nan")}
    sel = (t >= ti) & (t <= ti + window)
    if not sel.any():  # the crossing falls between the last two samples
        sel = t >= ti
    k = np.nonzero(sel)[0][np.argmax(p[sel])]
    return {"impact_time": ti, "peak": float(p[k]), "peak_time": float(t[k])}


def running_mean(t, p, width: float):
    """Centred running mean of ``p`` over ``width`` (units of ``t``) of a uniformly sampled record:
    ``(t_c, p_c)`` at the centres of the full windows (a record shorter than the width gives
    empty arrays; a width below two samples returns the record)."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    if len(t) < 2:
        return t, p
    dt = (t[-1] - t[0]) / (len(t) - 1)
    n = int(round(width / dt))
    if n < 2:
        return t, p
    k = np.full(n, 1.0 / n)
    return np.convolve(t, k, mode="valid"), np.convolve(p, k, mode="valid")


def averaged_peak(t, p, t0: float, window: float, width: float) -> float:
    """Largest running mean over ``width`` (``running_mean``) whose centre lies in
    ``[t0, t0 + window]``: the peak at a time resolution of ``width``. NaN if ``t0`` is NaN or no
    centre falls there."""
    if not math.isfinite(t0):
        return float("nan")
    tc, pc = running_mean(t, p, width)
    sel = (tc >= t0) & (tc <= t0 + window)
    return float(pc[sel].max()) if sel.any() else float("nan")


def roughness(t, p, t0: float, t1: float, bin_width: float, smooth_width: float) -> float:
    """How rough a record is over ``t0 <= t <= t1``: the record is first averaged in bins of
    ``bin_width`` (so that records sampled at different rates compare alike), then the RMS of the
    binned record about its own centred running mean over ``smooth_width`` is returned (units of
    ``p``): the fluctuation between the two time scales. NaN with fewer than three full windows."""
    t, p = np.asarray(t, float), np.asarray(p, float)
    sel = (t >= t0) & (t <= t1) & np.isfinite(p)
    if sel.sum() < 2:
        return float("nan")
    k = np.floor((t[sel] - t0) / bin_width).astype(np.int64)
    counts = np.bincount(k)
    full = counts > 0
    binned = (np.bincount(k, p[sel]) / np.maximum(counts, 1))[full]
    tb = (np.nonzero(full)[0] + 0.5) * bin_width
    tc, pc = running_mean(tb, binned, smooth_width)
    if len(pc) < 3:
        return float("nan")
    lo = (len(tb) - len(tc)) // 2
    return float(np.sqrt(np.mean((binned[lo:lo + len(pc)] - pc) ** 2)))


def window_stats(t, v, t0: float, t1: float) -> dict:
    """Mean, standard deviation and peak-to-peak (max - min) of ``v`` over ``t0 <= t <= t1``."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    sel = (t >= t0) & (t <= t1) & np.isfinite(v)
    if not sel.any():
        nan = float("nan")
        return {"mean": nan, "std": nan, "peak_to_peak": nan, "n_samples": 0}
    w = v[sel]
    return {"mean": float(w.mean()), "std": float(w.std()), "peak_to_peak": float(np.ptp(w)),
            "n_samples": int(sel.sum())}


def convergence_rate(h, err) -> dict:
    """Observed order of convergence of errors ``err`` at spacings ``h``: the least-squares slope of
    log err against log h (``rate``), and the rate between each consecutive pair
    (``pairwise``: log(e_k / e_k+1) / log(h_k / h_k+1)). Errors are taken in absolute value."""
    h, e = np.asarray(h, float), np.abs(np.asarray(err, float))
    ok = (h > 0) & (e > 0) & np.isfinite(e)
    h, e = h[ok], e[ok]
    pair = [float(math.log(e[k] / e[k + 1]) / math.log(h[k] / h[k + 1])) for k in range(len(h) - 1)]
    rate = float(np.polyfit(np.log(h), np.log(e), 1)[0]) if len(h) >= 2 else float("nan")
    return {"rate": rate, "pairwise": pair}


def self_convergence(h, curves) -> dict:
    """Observed order from the solutions themselves, without a reference: ``curves[k]`` is the
    solution at spacing ``h[k]`` (decreasing), sampled at common abscissae. With
    d_k = RMS(curves[k] - curves[k+1]), the order between consecutive pairs is
    log(d_k / d_k+1) / log(h_k / h_k+1) (Richardson; needs three or more spacings in a constant
    ratio to mean the order of the error)."""
    h = np.asarray(h, float)
    c = [np.asarray(y, float) for y in curves]
    d = [float(np.sqrt(np.mean((c[k] - c[k + 1]) ** 2))) for k in range(len(c) - 1)]
    order = [float(math.log(d[k] / d[k + 1]) / math.log(h[k] / h[k + 1])) if d[k + 1] > 0 else float("nan")
             for k in range(len(d) - 1)]
    return {"differences": d, "order": order}
