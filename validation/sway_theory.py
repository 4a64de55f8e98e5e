"""Faltinsen's (1978) linear solution of a swayed rectangular tank (the ``sway-sloshing`` case's
tank: L = 0.57 m, depth h = 0.15 m): the elevation series, the liquid's centre of gravity, the
steady force, the modal response to any prescribed motion, and fits of a numerical record
against them (used by ``validation/sway_sloshing.py``).

Odd modes i = 1, 3, 5, ... (the even ones are not forced by sway), k_i = i pi / L,
sigma_i^2 = g k_i tanh(k_i h); the modal elevation a_i (at the left wall, x' = x + L/2 = 0)
obeys a_i'' + sigma_i^2 a_i = C_i X'', C_i = 4 L sigma_i^2 / (g i^2 pi^2), and
eta(x', t) = sum_i a_i(t) cos(k_i x'). SI units; y is the sway axis (Faltinsen's x).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from warp_isph.analysis import linear_sway_force_ratio

G, RHO = 9.81, 1000.0
L, DEPTH, AMP = 0.57, 0.15, 0.005
N_MODES = 200

I_MODES = 2 * np.arange(N_MODES) + 1
K_MODES = I_MODES * math.pi / L
SIGMA_MODES = np.sqrt(G * K_MODES * np.tanh(K_MODES * DEPTH))
OMEGA_1 = float(SIGMA_MODES[0])
C_MODES = 4.0 * L * SIGMA_MODES**2 / (G * I_MODES**2 * math.pi**2)     # eta_i'' + s_i^2 eta_i = C_i X''
# the first even (symmetric) mode, k = 2 pi / L: not forced by sway at first order; at second order
# the products of the first-order motion force it (Faltinsen & Timokha, Sloshing, 2009, ch. 8)
K_2 = 2.0 * math.pi / L
OMEGA_2 = math.sqrt(G * K_2 * math.tanh(K_2 * DEPTH))
M_LIQUID = RHO * L * DEPTH


def series_eta(t, sigma, x_from_wall: float = 0.0, amp: float = AMP) -> np.ndarray:
    """Faltinsen's linear series [m] at distance x_from_wall from the left wall (x + L/2)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
    s = SIGMA_MODES
    coef = C_MODES * amp * sigma / (s**2 - sigma**2) * np.cos(K_MODES * x_from_wall)
    return (coef * (s * np.sin(s * t) - sigma * np.sin(sigma * t))).sum(axis=1)


def steady_force_ratio(sigma: float) -> float:
    """F / (m_l sigma^2 A) of the steady linear solution."""
    return linear_sway_force_ratio(sigma, L, DEPTH, G, N_MODES)


def linear_response(motion, t_end: float, x_from_wall: float, dt: float = 2.0e-4):
    """Linear modal response to the prescribed motion (any start): returns t, eta(x_from_wall), force.

    Modes a_i'' + sigma_i^2 a_i = C_i X''(t) from a_i = a_i' = 0 (the liquid at rest
    with the tank at rest), X'' piecewise linear between samples, integrated exactly
    (Duhamel); eta = sum a_i cos(k_i x'), force of the liquid on the tank
    F = -m_l X'' + sum (2 rho L^2 / (pi^2 i^2)) a_i'' (per unit breadth).
    """
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    acc = np.array([motion.sample(float(tt)).acc[1] for tt in t])          # sway acceleration, earth y
    s, c = SIGMA_MODES, C_MODES
    cs, sn = np.cos(s * dt), np.sin(s * dt)
    a, v = np.zeros_like(s), np.zeros_like(s)
    modes = np.zeros((len(t), len(s)))
    for n in range(1, len(t)):          # exact propagation of (a, a') for a forcing linear in time
        f0, f1 = c * acc[n - 1], c * acc[n]
        pv = (f1 - f0) / dt / s**2      # particular solution (f0 + slope tau) / s^2 and its slope
        ha, hv = a - f0 / s**2, v - pv
        a = f1 / s**2 + ha * cs + hv / s * sn
        v = pv - ha * s * sn + hv * cs
        modes[n] = a
    eta = modes @ np.cos(K_MODES * x_from_wall)
    weights = 2.0 * RHO * L**2 / (math.pi**2 * I_MODES**2)
    force = -M_LIQUID * acc + (c[None, :] * acc[:, None] - s[None, :]**2 * modes) @ weights
    return t, eta, force


def damped_series(t, sigma, x_from_wall: float, zeta: float, freq_scale: float = 1.0, modes: int = 50):
    """The series with its free oscillations damped (modal damping ratio zeta) and the free
    first mode's frequency scaled: a two-parameter picture of a numerical solution."""
    tt = np.atleast_1d(t)[:, None]
    s = SIGMA_MODES[:modes].copy()
    s[0] *= freq_scale
    coef = C_MODES[:modes] * AMP * sigma / (s**2 - sigma**2) * np.cos(K_MODES[:modes] * x_from_wall)
    return (coef * (s * np.sin(s * tt) * np.exp(-zeta * s * tt) - sigma * np.sin(sigma * tt))).sum(axis=1)


def fit_damping(t, eta, sigma, x_from_wall: float) -> dict:
    """Damping ratio and first-mode frequency ratio of the damped series closest to eta (RMS)."""
    best = None
    for zeta in np.arange(0.0, 0.0401, 0.001):
        for fs in np.arange(0.97, 1.0301, 0.001):
            r = float(np.sqrt(np.mean((eta - damped_series(t, sigma, x_from_wall, zeta, fs)) ** 2)))
            if best is None or r < best[0]:
                best = (r, zeta, fs)
    r, zeta, fs = best
    return {"zeta": float(zeta), "amplitude_loss_per_period": float(1.0 - math.exp(-2.0 * math.pi * zeta)),
            "mode_1_frequency_ratio": float(fs), "residual_rms_rel": r / float(np.sqrt(np.mean(eta**2)))}


def _modal_wall_amplitudes(t, sigma: float, amp: float) -> np.ndarray:
    """a_i(t) of the impulsive start from rest, X = amp sin(sigma t): (len(t), N_MODES) [m]."""
    tt = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
    s = SIGMA_MODES
    return C_MODES * amp * sigma / (s**2 - sigma**2) * (s * np.sin(s * tt) - sigma * np.sin(sigma * tt))


def cog_weights() -> np.ndarray:
    """The centre of gravity along y [m] per metre of each mode's wall amplitude: to first order
    y_G = (1 / (L h)) int y eta dy = sum_i a_i (1 / (L h)) int_0^L (x' - L/2) cos(k_i x') dx'
    = -sum_i 2 a_i / (L h k_i^2) (an integral of the record: no probe, mode 1 weighs 81x mode 3)."""
    return -2.0 / (L * DEPTH * K_MODES**2)


def series_cog(t, sigma: float, amp: float = AMP) -> np.ndarray:
    """The liquid's centre of gravity along y [m] (tank frame, from its still-water position) of the
    linear series."""
    return _modal_wall_amplitudes(t, sigma, amp) @ cog_weights()


def fit_free_mode(t, cog, sigma: float, amp: float = AMP) -> dict:
    """Least squares cog ~ s_f F(t) + B exp(-zeta w t) sin(w t + phi) + c, F the series' forced part:
    the forced response's scale s_f and the free first mode's frequency w, damping ratio zeta and
    amplitude against the series' (its higher free modes are left out: their share of y_G is ~1 %)."""
    t, cog = np.asarray(t, dtype=np.float64), np.asarray(cog, dtype=np.float64)
    w_c = cog_weights()
    s = SIGMA_MODES
    forced = -(C_MODES * amp * sigma**2 / (s**2 - sigma**2) * w_c).sum() * np.sin(sigma * t)
    b1 = C_MODES[0] * amp * sigma * s[0] / (s[0] ** 2 - sigma**2) * w_c[0]

    def model(p):
        sf, w, z, b, ph, c0 = p
        return sf * forced + b * np.exp(-z * w * t) * np.sin(w * t + ph) + c0

    r = least_squares(lambda p: model(p) - cog, [1.0, s[0], 0.001, b1, 0.0, 0.0])
    sf, w, z, b, ph, c0 = (float(v) for v in r.x)
    res = model(r.x) - cog
    return {"forced_scale": sf, "mode_1_frequency_ratio": w / float(s[0]), "zeta": z,
            "amplitude_loss_per_period": 1.0 - math.exp(-2.0 * math.pi * z), "mode_1_amplitude_ratio": b / b1,
            "mode_1_phase_deg": math.degrees(ph), "offset_m": c0,
            "residual_rms_rel": float(np.sqrt(np.mean(res**2)) / np.sqrt(np.mean(cog**2)))}


def spectral_peak(t, v, band: tuple[float, float]) -> dict:
    """Where a record's energy lies: the frequency [rad/s] of its largest spectral peak within ``band``
    (rad/s; a Hann window, zero-padded 32x, so the peak of one dominant component is located well
    inside the record's resolution 2 pi / T) and the share of its energy above 0.5 rad/s (the
    mean and the slowest drift left out) that lies in the band."""
    t, v = np.asarray(t, dtype=np.float64), np.asarray(v, dtype=np.float64)
    v = v - v.mean()
    n, dt = len(v), float(t[1] - t[0])
    f = np.abs(np.fft.rfft(v * np.hanning(n), 32 * n)) ** 2
    om = 2.0 * math.pi * np.fft.rfftfreq(32 * n, dt)
    inside = (om >= band[0]) & (om <= band[1])
    return {"peak_rad_s": float(om[inside][np.argmax(f[inside])]),
            "band_energy_share": float(f[inside].sum() / f[om > 0.5].sum()), "band_rad_s": list(band)}
