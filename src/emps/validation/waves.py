"""Water-wave theory and wave-record analysis for the wave validations (plain numpy, no I/O).

Linear (Airy) waves over depth h (Dean & Dalrymple 1991, "Water Wave Mechanics for Engineers and
Scientists", ch. 3-6):

- dispersion relation ``omega^2 = g k tanh(k h)`` (``wavenumber``), phase speed ``omega / k``,
  group speed ``c/2 (1 + 2kh / sinh 2kh)``;
- wavemaker transfer functions, wave height H over paddle stroke S (the stroke peak to peak, at
  the still-water line for a flap): piston ``H/S = 2 (cosh 2kh - 1) / (sinh 2kh + 2kh)``, which
  tends to 2 in deep water and to kh in shallow water; flap hinged at the floor ``H/S = 4
  (sinh kh / kh) (kh sinh kh - cosh kh + 1) / (sinh 2kh + 2kh)`` (2 and kh/2 in the limits);
- Ursell number ``H L^2 / h^3`` (small: linear or Stokes waves; large: cnoidal).

Solitary waves (Boussinesq's first-order profile as Goring 1978 generates it with a piston):
``eta = H sech^2(k (c t - x))``, ``k = sqrt(3 H / (4 d^3))``, ``c = sqrt(g (d + H))``; the piston
path of Goring (``goring_path``) follows ``dX/dt = c eta(X, t) / (d + eta(X, t))``, whose total
stroke is ``S = 2H / (k d)``, most of it within ``T = 2 (3.8 + H/d) / (k c)``.

Run-up of non-breaking solitary waves on a plane beach of slope beta (Synolakis 1987, J. Fluid
Mech. 185, 523-545): ``R/d = 2.831 sqrt(cot beta) (H/d)^(5/4)``, for waves that do not break,
``H/d < 0.818 (cot beta)^(-10/9)``, and long enough for the asymptotic result, ``sqrt(H/d) >>
0.288 tan beta``.

Record analysis: a zero-phase low-pass filter (``lowpass``: a level probe's record without its
particle noise), zero up-crossing analysis (``zero_crossing``: each wave from one up-crossing of the
mean level to the next, its height from crest to trough), a least-squares fit of one harmonic
(``harmonic_fit``: amplitude and phase at a known frequency), the wavelength from the phase lag
between two gauges (``wavelength_from_phases``), the height's exponential decay along the flume
(``decay_fit``), and crests: the highest sample refined (``crest_time``), or a sech^2 fitted to the
whole pulse (``fit_pulse``).
"""

from __future__ import annotations

import math

import numpy as np

# (the wave maker's, one copy: the validation reads them from here)
from emps.walls.motion import (  # noqa: F401
    goring_duration,
    goring_path,
    goring_stroke,
    solitary_celerity,
    solitary_k,
)

# -- linear waves -------------------------------------------------------------------------------


def wavenumber(omega: float, depth: float, g: float = 9.81) -> float:
    """The wavenumber k (1/m) of ``omega^2 = g k tanh(k depth)``: Newton's method on ``x tanh x =
    omega^2 depth / g`` (x = k depth) from Eckart's approximation, to machine precision."""
    if not (omega > 0 and depth > 0 and g > 0):
        raise ValueError("omega, depth and g must be positive")
    y = omega * omega * depth / g
    x = y / math.sqrt(math.tanh(y)) if y < 20 else y  # Eckart (1952); deep water: x = y
    for _ in range(50):
        t = math.tanh(x)
        f = x * t - y
        dx = f / (t + x * (1.0 - t * t))
        x -= dx
        if abs(dx) <= 1e-15 * x:
            break
    return x / depth


def wavelength(period: float, depth: float, g: float = 9.81) -> float:
    """Linear wavelength (m) of waves of ``period`` (s) over ``depth`` (m)."""
    return 2.0 * math.pi / wavenumber(2.0 * math.pi / period, depth, g)


def period_of(length: float, depth: float, g: float = 9.81) -> float:
    """Linear period (s) of waves of wavelength ``length`` (m) over ``depth``: the dispersion relation
    read the other way."""
    k = 2.0 * math.pi / length
    return 2.0 * math.pi / math.sqrt(g * k * math.tanh(k * depth))


def phase_speed(k: float, depth: float, g: float = 9.81) -> float:
    return math.sqrt(g * math.tanh(k * depth) / k)


def group_speed(k: float, depth: float, g: float = 9.81) -> float:
    kh2 = 2.0 * k * depth
    n = 0.5 * (1.0 + (kh2 / math.sinh(kh2) if kh2 < 700 else 0.0))
    return n * phase_speed(k, depth, g)


def piston_height_ratio(kh: float) -> float:
    """H/S of a piston wavemaker (linear theory, Dean & Dalrymple eq 6.21): 2 (cosh 2kh - 1) /
    (sinh 2kh + 2kh); -> kh as kh -> 0, -> 2 as kh -> infinity."""
    x = 2.0 * kh
    if x > 700:
        return 2.0
    return 2.0 * (math.cosh(x) - 1.0) / (math.sinh(x) + x)


def flap_height_ratio(kh: float) -> float:
    """H/S of a flap wavemaker hinged at the floor, S its stroke at the still-water line (Dean &
    Dalrymple eq 6.22): 4 (sinh kh / kh) (kh sinh kh - cosh kh + 1) / (sinh 2kh + 2kh); -> kh/2
    as kh -> 0, -> 2 as kh -> infinity."""
    if kh > 350:
        return 2.0 * (kh - 1.0) / kh
    s, c = math.sinh(kh), math.cosh(kh)
    return 4.0 * (s / kh) * (kh * s - c + 1.0) / (math.sinh(2.0 * kh) + 2.0 * kh)


def ursell(height: float, length: float, depth: float) -> float:
    """Ursell number H L^2 / h^3."""
    return height * length * length / depth**3


# -- solitary waves -----------------------------------------------------------------------------


def solitary_eta(x, t, height: float, depth: float, g: float = 9.81, x0: float = 0.0, t0: float = 0.0):
    """H sech^2(k (c (t - t0) - (x - x0))): the crest at x0 at time t0, moving towards +x."""
    k, c = solitary_k(height, depth), solitary_celerity(height, depth, g)
    return height / np.cosh(k * (c * (np.asarray(t, float) - t0) - (np.asarray(x, float) - x0))) ** 2


# -- run-up (Synolakis 1987) --------------------------------------------------------------------


def synolakis_runup(h_over_d: float, cot_beta: float) -> float:
    """R/d = 2.831 sqrt(cot beta) (H/d)^(5/4): maximum run-up of a non-breaking solitary wave."""
    return 2.831 * math.sqrt(cot_beta) * h_over_d**1.25


def synolakis_breaking_limit(cot_beta: float) -> float:
    """The largest H/d that does not break during run-up: 0.818 (cot beta)^(-10/9)."""
    return 0.818 * cot_beta ** (-10.0 / 9.0)


def synolakis_validity(h_over_d: float, cot_beta: float) -> float:
    """sqrt(H/d) / (0.288 tan beta): the run-up law's asymptotic condition asks this to be >> 1."""
    return math.sqrt(h_over_d) / (0.288 / cot_beta)


# -- record analysis ----------------------------------------------------------------------------


def lowpass(t, v, cutoff: float, order: int = 4) -> np.ndarray:
    """``v`` (sampled uniformly at ``t``) through a zero-phase Butterworth low-pass filter of
    ``order`` (applied forwards and backwards: ``scipy.signal.filtfilt``, amplitude response
    1 / (1 + (f / cutoff)^(2 order))), ``cutoff`` in Hz: a level probe's record without the
    particle noise of its highest particle (steps of a fraction of l0 from one probe row to the
    next) and with the wave and its first harmonics. NaN samples are bridged linearly first; a
    record too short for the filter is returned as it is."""
    from scipy.signal import butter, filtfilt

    t, v = np.asarray(t, float), np.asarray(v, float)
    ok = np.isfinite(v)
    if ok.sum() < 2:
        return v.copy()
    v = np.interp(t, t[ok], v[ok])
    dt = (t[-1] - t[0]) / (len(t) - 1)
    wn = 2.0 * cutoff * dt  # the cutoff over the Nyquist frequency
    if not 0 < wn < 1:
        return v
    b, a = butter(order, wn)
    if len(v) <= 3 * max(len(a), len(b)):
        return v
    return filtfilt(b, a, v)


def decay_fit(x, heights) -> tuple[float, float]:
    """(H0, alpha) of the least-squares fit ln H = ln H0 - alpha x of wave ``heights`` at positions
    ``x`` (m from the wavemaker): the height the waves leave the paddle with and their decay
    (1/m); NaN with fewer than two finite positive heights."""
    x, h = np.asarray(x, float), np.asarray(heights, float)
    ok = np.isfinite(h) & (h > 0)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    slope, icpt = np.polyfit(x[ok], np.log(h[ok]), 1)
    return float(math.exp(icpt)), float(-slope)


def _extremum(t, v, i: int, sign: float) -> tuple[float, float]:
    """The extremum near sample i (a maximum for sign > 0) refined by the parabola through i - 1,
    i, i + 1 (time, value); the sample itself at the ends of the record or on a flat top."""
    if 0 < i < len(v) - 1:
        y0, y1, y2 = v[i - 1], v[i], v[i + 1]
        den = y0 - 2.0 * y1 + y2
        if den * sign < 0:
            p = 0.5 * (y0 - y2) / den  # offset in samples, |p| <= 1/2 at a true extremum
            if abs(p) <= 1.0:
                h = 0.5 * (t[i + 1] - t[i - 1])
                return float(t[i] + p * h), float(y1 - 0.25 * (y0 - y2) * p)
    return float(t[i]), float(v[i])


def zero_crossing(t, eta, t0: float = -math.inf, t1: float = math.inf, mean: float | None = None) -> dict:
    """Zero up-crossing analysis of ``eta`` over ``t0 <= t <= t1``.

    The record minus its mean over the window (or minus ``mean`` when given) is cut at its
    up-crossings (linear between samples); each complete wave between two consecutive
    up-crossings has a period (their time difference) and a height (its crest minus its trough,
    both refined by a parabola through the three samples around them). Returns ``heights``,
    ``periods``, ``crest_times``, ``crossings`` (lists), their means ``H``, ``T``, the
    standard deviations ``H_std``, ``T_std``, ``n_waves`` and the level used ``mean``. With fewer
    than two up-crossings the means are NaN."""
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    sel = (t >= t0) & (t <= t1) & np.isfinite(eta)
    t, eta = t[sel], eta[sel]
    m = float(np.mean(eta)) if mean is None and len(eta) else (mean if mean is not None else float("nan"))
    v = eta - m
    up = np.nonzero((v[:-1] < 0) & (v[1:] >= 0))[0]
    cross = [float(t[i] - v[i] * (t[i + 1] - t[i]) / (v[i + 1] - v[i])) for i in up]
    heights, periods, crests = [], [], []
    for a, b, ta, tb in zip(up[:-1], up[1:], cross[:-1], cross[1:]):
        seg = slice(a + 1, b + 1)
        ic = a + 1 + int(np.argmax(v[seg]))
        it = a + 1 + int(np.argmin(v[seg]))
        tc, vc = _extremum(t, v, ic, 1.0)
        _, vt = _extremum(t, v, it, -1.0)
        heights.append(vc - vt)
        periods.append(tb - ta)
        crests.append(tc)
    nan = float("nan")
    return {"heights": heights, "periods": periods, "crest_times": crests, "crossings": cross,
            "H": float(np.mean(heights)) if heights else nan, "T": float(np.mean(periods)) if periods else nan,
            "H_std": float(np.std(heights)) if heights else nan, "T_std": float(np.std(periods)) if periods else nan,
            "n_waves": len(heights), "mean": m}


def harmonic_fit(t, eta, frequency: float, t0: float = -math.inf, t1: float = math.inf) -> dict:
    """Least-squares fit of ``m + a cos(w t) + b sin(w t)`` (w = 2 pi ``frequency``) over ``t0 <= t <=
    t1``: ``amplitude`` sqrt(a^2 + b^2), ``phase`` phi in (-pi, pi] with the fit ``m + amplitude
    cos(w t - phi)``, ``mean`` m and ``rms_residual``."""
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    sel = (t >= t0) & (t <= t1) & np.isfinite(eta)
    t, eta = t[sel], eta[sel]
    nan = float("nan")
    if len(t) < 4:
        return {"amplitude": nan, "phase": nan, "mean": nan, "rms_residual": nan}
    w = 2.0 * math.pi * frequency
    A = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    (m, a, b), *_ = np.linalg.lstsq(A, eta, rcond=None)
    res = eta - A @ np.array([m, a, b])
    return {"amplitude": float(math.hypot(a, b)), "phase": float(math.atan2(b, a)), "mean": float(m),
            "rms_residual": float(np.sqrt(np.mean(res**2)))}


def wavelength_from_phases(phase_near: float, phase_far: float, distance: float) -> float:
    """Wavelength (m) of a wave travelling from a gauge to another ``distance`` (m) further on,
    from the phases of ``harmonic_fit`` at the two (the far one lags: its phase is larger by k
    distance); the lag is taken in (0, 2 pi], so the gauges must be less than a wavelength apart."""
    lag = (phase_far - phase_near) % (2.0 * math.pi)
    if lag == 0.0:
        lag = 2.0 * math.pi
    return 2.0 * math.pi * distance / lag


def crest_time(t, eta, t0: float = -math.inf, t1: float = math.inf) -> tuple[float, float]:
    """(time, value) of the largest ``eta`` over ``t0 <= t <= t1``, refined by the parabola through
    the three samples around it; (NaN, NaN) without samples."""
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    sel = (t >= t0) & (t <= t1) & np.isfinite(eta)
    if not sel.any():
        return float("nan"), float("nan")
    idx = np.nonzero(sel)[0]
    i = int(idx[np.argmax(eta[idx])])
    return _extremum(t, eta, i, 1.0)


def fit_pulse(t, eta, t_guess: float, width: float) -> tuple[float, float, float]:
    """(height, crest time, width) of ``b + H sech^2((t - t_c) / w)`` fitted by least squares to
    ``eta`` over ``t_guess - 2 width <= t <= t_guess + 2 width``: the crest of a solitary wave from
    the whole pulse rather than from its highest sample (a particle record's noise raises a maximum
    and shifts its time). ``width`` is the first guess of w (1 / (k c) for a solitary wave).
    Falls back to ``crest_time`` (and w = ``width``) when the fit fails."""
    from scipy.optimize import curve_fit

    t, eta = np.asarray(t, float), np.asarray(eta, float)
    sel = (t >= t_guess - 2 * width) & (t <= t_guess + 2 * width) & np.isfinite(eta)
    tc0, h0 = crest_time(t, eta, t_guess - width, t_guess + width)
    if sel.sum() < 8 or not math.isfinite(h0):
        return h0, tc0, width

    def f(tt, b, H, tc, w):
        return b + H / np.cosh((tt - tc) / w) ** 2

    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (an exact pulse leaves the covariance undefined)
            (b, H, tc, w), _ = curve_fit(f, t[sel], eta[sel], p0=[0.0, h0, tc0, width], maxfev=4000)
    except (RuntimeError, ValueError):
        return h0, tc0, width
    if not (H > 0 and abs(tc - tc0) < width and 0.2 * width < abs(w) < 5 * width):
        return h0, tc0, width
    return float(H + b), float(tc), float(abs(w))
