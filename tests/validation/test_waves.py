"""The wave theory of the wave validations (validation/waves.py) against exact and known values, and
the record analysis on synthetic records with exact answers."""

import math

import numpy as np
import pytest

from emps.validation import waves as W

G = 9.81


# -- dispersion -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kh", [1e-3, 0.05, 0.3, 0.8254, 1.0, math.pi, 6.0, 30.0])
def test_wavenumber_solves_the_dispersion_relation(kh):
    h = 0.2
    omega = math.sqrt(G * kh / h * math.tanh(kh))
    assert W.wavenumber(omega, h, G) * h == pytest.approx(kh, rel=1e-13)


def test_dispersion_deep_and_shallow_limits():
    # deep water: L = g T^2 / (2 pi); shallow: L = T sqrt(g h)
    assert W.wavelength(1.0, 50.0, G) == pytest.approx(G / (2 * math.pi), rel=1e-12)
    assert W.wavelength(100.0, 0.1, G) == pytest.approx(100.0 * math.sqrt(G * 0.1), rel=1e-4)
    # the shallow limit's first correction: c = sqrt(gh) (1 - (kh)^2 / 6); here kh = 2e-3
    L = W.wavelength(100.0, 0.1, G)
    kh = 2 * math.pi / L * 0.1
    assert L / 100.0 == pytest.approx(math.sqrt(G * 0.1) * (1 - kh**2 / 6), rel=1e-9)
    # the period read back
    assert W.period_of(W.wavelength(1.2, 0.2, G), 0.2, G) == pytest.approx(1.2, rel=1e-13)


def test_group_speed_limits():
    h = 1.0
    k_deep, k_shallow = 40.0, 1e-4
    assert W.group_speed(k_deep, h, G) == pytest.approx(0.5 * math.sqrt(G / k_deep), rel=1e-12)
    assert W.group_speed(k_shallow, h, G) == pytest.approx(math.sqrt(G * h), rel=1e-7)
    assert W.phase_speed(k_shallow, h, G) == pytest.approx(math.sqrt(G * h), rel=1e-7)


# -- wavemaker transfer functions -------------------------------------------------------------------
def test_piston_transfer_function_limits_and_a_value():
    for kh in (1e-4, 1e-3):
        assert W.piston_height_ratio(kh) == pytest.approx(kh, rel=1e-5)  # shallow: H/S = kh
    for kh in (20.0, 400.0, 1e4):
        assert W.piston_height_ratio(kh) == pytest.approx(2.0, rel=1e-12)  # deep: H/S = 2
    # kh = 1: 2 (cosh 2 - 1) / (sinh 2 + 2)
    assert W.piston_height_ratio(1.0) == pytest.approx(2 * (math.cosh(2) - 1) / (math.sinh(2) + 2), rel=1e-15)
    # increasing in kh
    ks = np.linspace(0.01, 6, 200)
    assert np.all(np.diff([W.piston_height_ratio(k) for k in ks]) > 0)


def test_flap_transfer_function_limits():
    for kh in (1e-3, 1e-2):
        assert W.flap_height_ratio(kh) == pytest.approx(kh / 2, rel=1e-4)  # shallow: H/S = kh / 2
    assert W.flap_height_ratio(30.0) == pytest.approx(2.0 * 29.0 / 30.0, rel=1e-12)
    assert W.flap_height_ratio(1e4) == pytest.approx(2.0, rel=1e-3)
    # the flap moves less water than the piston of the same stroke
    for kh in (0.2, 0.8, 2.0):
        assert W.flap_height_ratio(kh) < W.piston_height_ratio(kh)


# -- solitary waves and Goring's piston -------------------------------------------------------------
def test_solitary_constants():
    H, d = 0.03, 0.2
    k = W.solitary_k(H, d)
    assert k == pytest.approx(math.sqrt(3 * 0.03 / (4 * 0.008)), rel=1e-15)
    assert W.solitary_celerity(H, d, G) == pytest.approx(math.sqrt(G * 0.23), rel=1e-15)
    assert W.goring_stroke(H, d) == pytest.approx(math.sqrt(16 * H * d / 3), rel=1e-13)
    assert W.solitary_eta(1.0, 0.0, H, d, G, x0=1.0) == pytest.approx(H, rel=1e-15)


def test_goring_path_satisfies_its_ode_and_makes_the_stroke():
    H, d, start = 0.03, 0.2, 0.5
    T = W.goring_duration(H, d, G)
    t = np.linspace(0, start + 3 * T, 20001)
    X = W.goring_path(t, H, d, G, start)
    assert np.all(X[t <= start] == 0.0) and np.all(np.diff(X) >= 0)
    k, c = W.solitary_k(H, d), W.solitary_celerity(H, d, G)
    # dX/dt = c eta(X, t) / (d + eta(X, t)), eta = H sech^2(k (c (t - start - T/2) - X))
    eta = H / np.cosh(k * (c * (t - start - T / 2) - X)) ** 2
    u = c * eta / (d + eta)
    dXdt = np.gradient(X, t)
    inside = t > start + 1e-3
    assert np.max(np.abs(dXdt - u)[inside]) < 1e-6 * c
    S = W.goring_stroke(H, d)
    # 2 T after the end the stroke is made: X -> (H / (k d)) (1 + tanh(k c T / 2)), S less 2 exp(-k c T) / 2
    assert X[-1] == pytest.approx(H / (k * d) * (1 + math.tanh(k * c * T / 2)), rel=1e-9)
    assert X[-1] == pytest.approx(S, rel=1e-3)
    assert W.goring_path(start + T, H, d, G, start) > 0.99 * S  # within T


# -- Synolakis -------------------------------------------------------------------------------------
def test_synolakis_law_and_criteria():
    assert W.synolakis_runup(1.0, 1.0) == pytest.approx(2.831)
    assert W.synolakis_runup(0.0185, 19.85) == pytest.approx(2.831 * math.sqrt(19.85) * 0.0185**1.25, rel=1e-15)
    assert W.synolakis_runup(16 * 0.01, 4.0) / W.synolakis_runup(0.01, 4.0) == pytest.approx(32.0)  # (H/d)^(5/4)
    assert W.synolakis_breaking_limit(1.0) == pytest.approx(0.818)
    assert W.synolakis_breaking_limit(19.85) == pytest.approx(0.818 / 19.85 ** (10 / 9), rel=1e-15)
    assert W.synolakis_breaking_limit(19.85) == pytest.approx(0.0296, abs=1e-4)  # the lab slope: H/d < 0.03
    assert W.synolakis_validity(0.0144, 1.0 / 0.5) == pytest.approx(0.12 / 0.144)


# -- zero crossings, harmonic fit, wavelength ---------------------------------------------------------
@pytest.mark.parametrize("phase", [0.0, 0.7, 2.5])
def test_zero_crossing_of_a_sampled_sine_is_exact(phase):
    H, T, mean = 0.0286, 1.2, 0.2
    t = np.arange(0.0, 20.0, 0.005)
    eta = mean + H / 2 * np.sin(2 * np.pi * t / T + phase)
    r = W.zero_crossing(t, eta, 2.0, 18.0)
    n = r["n_waves"]
    assert n in (12, 13)  # complete waves between up-crossings within 16 s
    assert r["H"] == pytest.approx(H, rel=1e-6)
    assert r["T"] == pytest.approx(T, rel=1e-9)
    assert r["H_std"] < 1e-6 * H and r["T_std"] < 1e-9
    assert r["mean"] == pytest.approx(mean, abs=0.05 * H)  # the window holds 13.3 periods: nearly the mean
    # about the true mean, the crests sit a quarter period after the up-crossings
    r = W.zero_crossing(t, eta, 2.0, 18.0, mean=mean)
    assert r["H"] == pytest.approx(H, rel=1e-6)
    assert np.allclose(np.array(r["crest_times"]) - np.array(r["crossings"][:-1]), T / 4, atol=1e-6)


def test_zero_crossing_of_waves_of_two_heights_and_a_given_mean():
    # waves alternating 2 and 4 cm high, period 1 s, about a mean of exactly 0: up-crossings at
    # k + 0.3, each wave of one amplitude from one to the next
    t = np.arange(0.0, 10.0, 0.001)
    a = np.where(np.floor(t - 0.3) % 2 == 0, 0.01, 0.02)
    eta = a * np.sin(2 * np.pi * (t - 0.3))
    r = W.zero_crossing(t, eta, mean=0.0)
    assert r["n_waves"] == 9
    assert sorted(set(np.round(r["heights"], 9))) == [0.02, 0.04]
    assert r["H"] == pytest.approx((5 * 0.02 + 4 * 0.04) / 9, rel=1e-6)
    assert r["T"] == pytest.approx(1.0, rel=1e-9)
    assert math.isnan(W.zero_crossing(t, 0 * t + 1.0)["H"])  # no crossing


def test_harmonic_fit_and_wavelength_from_two_gauges():
    T, L, H = 1.2, 1.52, 0.03
    w, k = 2 * np.pi / T, 2 * np.pi / L
    t = np.arange(0, 12, 0.005)
    x1, x2 = 0.5, 1.5
    e1 = 0.2 + H / 2 * np.cos(w * t - k * x1)
    e2 = 0.2 + H / 2 * np.cos(w * t - k * x2) + 1e-3 * np.cos(2 * w * t)  # a second harmonic is ignored
    f1, f2 = W.harmonic_fit(t, e1, 1 / T), W.harmonic_fit(t, e2, 1 / T, 1.2, 10.8)
    assert f1["amplitude"] == pytest.approx(H / 2, rel=1e-12) and f1["mean"] == pytest.approx(0.2, rel=1e-12)
    assert f2["amplitude"] == pytest.approx(H / 2, rel=1e-4)  # 8 periods sampled at both ends: a little leakage
    assert W.wavelength_from_phases(f1["phase"], f2["phase"], x2 - x1) == pytest.approx(L, rel=1e-5)
    assert W.wavelength_from_phases(3.0, -3.0, 1.0) == pytest.approx(2 * math.pi / (2 * math.pi - 6.0))


def test_crest_time_is_refined_between_samples():
    H, d = 0.03, 0.2
    t = np.arange(0, 5, 0.01)
    eta = W.solitary_eta(1.0, t, H, d, G, x0=1.0 - W.solitary_celerity(H, d, G) * 2.3456)  # crest at t = 2.3456
    tc, hc = W.crest_time(t, eta)
    assert tc == pytest.approx(2.3456, abs=1e-4) and hc == pytest.approx(H, rel=1e-4)


def test_lowpass_keeps_the_wave_and_removes_particle_noise():
    T, H = 1.2, 0.0286
    t = np.arange(0.0, 12.0, 0.005)
    wave = H / 2 * np.cos(2 * np.pi * t / T) + 0.1 * H / 2 * np.cos(4 * np.pi * t / T)  # and a second harmonic
    noise = 0.002 * np.random.default_rng(1).standard_normal(len(t))  # 2 mm rms: the level probe's steps
    f = W.lowpass(t, wave + noise, 4.0 / T)
    inside = (t > 1.0) & (t < 11.0)
    assert np.std((f - wave)[inside]) < 0.25 * 0.002  # the noise above 3.3 Hz is gone (Nyquist 100 Hz)
    # the wave and its second harmonic pass (amplitude response 1 / (1 + (f / fc)^8) at 1/4 and 1/2 of fc)
    clean = W.lowpass(t, wave, 4.0 / T)
    assert np.max(np.abs(clean - wave)[inside]) < 2e-3 * H
    z = W.zero_crossing(t, f, 1.0, 11.0, mean=0.0)
    assert z["T"] == pytest.approx(T, rel=1e-3)
    assert z["H"] == pytest.approx(np.ptp(wave[inside]), rel=0.02)
    assert W.zero_crossing(t, wave + noise, 1.0, 11.0, mean=0.0)["n_waves"] > 20  # unfiltered: spurious waves


def test_lowpass_keeps_a_solitary_crest():
    H, d = 0.03, 0.2
    t = np.arange(0.0, 6.0, 0.005)
    eta = W.solitary_eta(0.0, t, H, d, G, x0=-W.solitary_celerity(H, d, G) * 3.0)  # crest at t = 3 s
    # the crest's time scale is 1 / (k c); ten times its frequency k c / (2 pi) keeps the crest
    fc = 10 * W.solitary_k(H, d) * W.solitary_celerity(H, d, G) / (2 * np.pi)
    tc, hc = W.crest_time(t, W.lowpass(t, eta, fc))
    assert hc == pytest.approx(H, rel=1e-4) and tc == pytest.approx(3.0, abs=1e-6)
    assert W.crest_time(t, W.lowpass(t, eta, fc / 2))[1] < (1 - 1e-3) * H  # half that cuts it


def test_decay_fit():
    x = np.array([0.3, 0.65, 1.0])
    H0, a = W.decay_fit(x, 0.028 * np.exp(-0.3 * x))
    assert H0 == pytest.approx(0.028, rel=1e-12) and a == pytest.approx(0.3, rel=1e-12)
    assert all(math.isnan(v) for v in W.decay_fit([0.3], [0.02]))


def test_fit_pulse_recovers_a_noisy_solitary_crest():
    H, d = 0.03, 0.2
    k, c = W.solitary_k(H, d), W.solitary_celerity(H, d, G)
    t = np.arange(0.0, 6.0, 0.005)
    eta = W.solitary_eta(0.0, t, H, d, G, x0=-c * 3.1234)  # crest at t = 3.1234 s
    Hf, tc, w = W.fit_pulse(t, eta, 3.0, 1 / (k * c))
    assert Hf == pytest.approx(H, rel=1e-9) and tc == pytest.approx(3.1234, abs=1e-9)
    assert w == pytest.approx(1 / (k * c))
    noisy = eta + 0.0025 * np.random.default_rng(2).standard_normal(len(t))  # 2.5 mm rms, 8 % of H
    Hf, tc, _ = W.fit_pulse(t, noisy, 3.0, 1 / (k * c))
    assert Hf == pytest.approx(H, rel=0.02) and tc == pytest.approx(3.1234, abs=0.01)
    assert W.crest_time(t, noisy)[1] > 1.1 * H  # the highest noisy sample reads high
