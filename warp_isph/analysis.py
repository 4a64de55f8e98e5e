"""Post-processing: period fits and linear / third-order sloshing theory (numpy only)."""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np


def linear_period(L: float, h: float, g: float = 9.81, mode: int = 1) -> float:
    """First-order natural period [s] of mode ``mode`` in a rectangular tank of length ``L`` [m],
    depth ``h`` [m] and gravity ``g`` [m/s^2]: 2 pi / sqrt(g k tanh(k h)), k = mode pi / L."""
    k = mode * math.pi / L
    return 2.0 * math.pi / math.sqrt(g * k * math.tanh(k * h))


def third_order_period(L: float, h: float, a: float, g: float = 9.81) -> float:
    """Tadjbakhsh & Keller (1960) third-order period [s] of the first mode: tank length ``L``
    [m], depth ``h`` [m], surface amplitude ``a`` [m], gravity ``g`` [m/s^2]."""
    k = math.pi / L
    w0 = math.sqrt(math.tanh(k * h))
    w2 = (9.0 * w0**-7 - 12.0 * w0**-3 - 3.0 * w0 - 2.0 * w0**5) / 32.0
    eps = k * a
    w = w0 + 0.5 * eps**2 * w2             # in units with k = g = 1
    return 2.0 * math.pi / (w * math.sqrt(g * k))


def _design(t, omega, gamma):
    e = np.exp(-gamma * t)
    return np.stack([np.ones_like(t), e * np.cos(omega * t), e * np.sin(omega * t),
                     np.cos(2 * omega * t), np.sin(2 * omega * t)], axis=1)


def _residual(t, y, omega, gamma):
    A = _design(t, omega, gamma)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    return float(r @ r), coef


def fit_damped_harmonic(t: np.ndarray, y: np.ndarray, period_guess: float | None = None) -> dict[str, float]:
    """Least-squares fit of y = c0 + e^(-gamma t)(a cos wt + b sin wt) + second harmonic.

    Variable projection: the linear coefficients are solved exactly for each
    (omega, gamma); those two are found by a grid search and Nelder-Mead.
    Returns period [s], decay rate gamma [1/s], amplitude ratio per period
    exp(-gamma T), first-harmonic amplitude at t = 0 and its phase (the first
    harmonic is amplitude e^(-gamma t) cos(omega t - phase)), offset, rms residual.

    t: sample times [s], (n,); y: samples, (n,) (NaNs dropped); period_guess [s]:
    None takes the FFT peak. Keys: period, decay_rate, amplitude_ratio_per_period,
    amplitude, phase [rad], offset, rms_residual (units of y), samples (int).
    Raises ValueError for fewer than 8 finite samples.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if len(t) < 8:
        raise ValueError("too few samples to fit a period")
    if period_guess is None:
        f = np.fft.rfftfreq(len(t), d=float(np.mean(np.diff(t))))
        spec = np.abs(np.fft.rfft(y - y.mean()))
        period_guess = 1.0 / f[1 + int(np.argmax(spec[1:]))]
    w0 = 2.0 * math.pi / period_guess
    best = None
    for w in np.linspace(0.8 * w0, 1.2 * w0, 81):
        for g in (0.0, 0.05 * w0 / (2 * math.pi), 0.2 * w0 / (2 * math.pi)):
            val, _ = _residual(t, y, w, g)
            if best is None or val < best[0]:
                best = (val, w, g)
    # Nelder-Mead on (omega, gamma)
    simplex = [np.array([best[1], best[2]]), np.array([best[1] * 1.002, best[2]]),
               np.array([best[1], best[2] + 0.01 * w0])]
    fval = [_residual(t, y, *p)[0] for p in simplex]
    for _ in range(400):
        order = np.argsort(fval)
        simplex = [simplex[i] for i in order]
        fval = [fval[i] for i in order]
        centroid = 0.5 * (simplex[0] + simplex[1])
        xr = centroid + (centroid - simplex[2])
        fr = _residual(t, y, *xr)[0]
        if fr < fval[0]:
            xe = centroid + 2.0 * (centroid - simplex[2])
            fe = _residual(t, y, *xe)[0]
            simplex[2], fval[2] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < fval[1]:
            simplex[2], fval[2] = xr, fr
        else:
            xc = centroid + 0.5 * (simplex[2] - centroid)
            fc = _residual(t, y, *xc)[0]
            if fc < fval[2]:
                simplex[2], fval[2] = xc, fc
            else:
                for i in (1, 2):
                    simplex[i] = simplex[0] + 0.5 * (simplex[i] - simplex[0])
                    fval[i] = _residual(t, y, *simplex[i])[0]
        if abs(fval[2] - fval[0]) <= 1e-14 * max(1.0, fval[0]) and np.linalg.norm(simplex[2] - simplex[0]) < 1e-10 * w0:
            break
    omega, gamma = simplex[int(np.argmin(fval))]
    val, coef = _residual(t, y, omega, gamma)
    period = 2.0 * math.pi / omega
    return {
        "period": float(period),
        "decay_rate": float(gamma),
        "amplitude_ratio_per_period": float(math.exp(-gamma * period)),
        "amplitude": float(math.hypot(coef[1], coef[2])),
        "phase": float(math.atan2(coef[2], coef[1])),
        "offset": float(coef[0]),
        "rms_residual": float(math.sqrt(val / len(t))),
        "samples": int(len(t)),
    }


def free_sloshing_fit(case_data: Mapping[str, Any],
                      history: Mapping[str, Sequence[float]]) -> dict[str, Any] | None:
    """Period and decay of a free-sloshing run (a cosine first-mode start, no tank motion).

    Fitted (:func:`fit_damped_harmonic`) on the liquid's centre of gravity along the tank's
    first horizontal axis (``cog_x``, or ``cog_y`` for a y-z section): an integral of the whole
    liquid, independent of where a probe stands. The wave probes' fits are reported beside it.
    None for other runs, zero gravity or a record shorter than 1.5 linear periods.

    case_data: a resolved case (:meth:`warp_isph.case.Case.to_dict`); history: output
    columns by name (``time`` [s], ``cog_x``/``cog_y`` [m], probe names). Returns the fit
    (periods [s], errors and ratios [-]) with ``probes`` and the raw ``fit``.
    Raises KeyError for a missing column, ValueError if under 8 finite ``cog`` samples.
    """
    f, tank = case_data["fluid"], case_data["tank"]
    motion = case_data.get("motion") or {}
    if f["surface"] != "cosine" or f["surface_mode"] != 1 or f["surface_amplitude"] == 0.0:
        return None
    if motion and motion.get("kind", "none") != "none":
        return None
    if not case_data["gravity"] > 0.0:      # without gravity the liquid does not slosh: no period
        return None
    t = np.asarray(history["time"], dtype=np.float64)
    keep = t > 0.0          # the loads (and centre of gravity) are those of a step: none at t = 0
    t = t[keep]
    L, h, g = tank["size"][0], f["fill_height"], case_data["gravity"]
    T1 = linear_period(L, h, g)
    T3 = third_order_period(L, h, abs(f["surface_amplitude"]), g)
    if len(t) < 8 or t[-1] < 1.5 * T1:
        return None
    axis = "y" if (len(tank["size"]) == 2 and tank.get("plane") == "yz") else "x"
    measure = f"cog_{axis}"
    fit = fit_damped_harmonic(t, np.asarray(history[measure], dtype=np.float64)[keep], T1)

    def summary(fr: dict) -> dict:
        return {"period_s": fr["period"], "period_error_vs_third_order": fr["period"] / T3 - 1.0,
                "amplitude_ratio_per_period": fr["amplitude_ratio_per_period"],
                "amplitude_loss_per_period": 1.0 - fr["amplitude_ratio_per_period"]}

    probes = {}
    for p in case_data["output"]["probes"]:
        y = np.asarray(history.get(p["name"], []), dtype=np.float64)
        y = y[keep] if len(y) == len(keep) else y
        if len(y) == len(t) and np.count_nonzero(np.isfinite(y)) >= 8:
            probes[p["name"]] = summary(fit_damped_harmonic(t, y, T1))
    return {"measure": measure, **summary(fit), "period_linear_s": T1, "period_third_order_s": T3,
            "periods_fitted": float(t[-1] / fit["period"]), "probes": probes, "fit": fit}


def linear_sway_force_ratio(sigma: float, L: float, h: float, g: float = 9.81, modes: int = 200) -> float:
    """Faltinsen (1978): the steady horizontal force of a rectangular tank (length ``L``, depth ``h``
    [m]) swayed as A sin(sigma t) [rad/s], over that of the frozen liquid m_l sigma^2 A:
    1 + sum_i 8 tanh(k_i h) / (pi^3 i^3 h / L) sigma^2 / (sigma_i^2 - sigma^2), odd i, k_i = i pi / L.
    Signed (negative above the first resonance: the force is then opposite to the frozen liquid's)."""
    i = 2 * np.arange(modes) + 1
    k = i * math.pi / L
    s2 = g * k * np.tanh(k * h)
    return float(1.0 + np.sum(8.0 * np.tanh(k * h) / (math.pi**3 * i**3 * h / L) * sigma**2 / (s2 - sigma**2)))


def fit_forced_harmonic(t: np.ndarray, y: np.ndarray, sigma: float, omega_free: Sequence[float],
                        phase0: float = 0.0, scan: float = 0.1) -> dict[str, float]:
    """Least squares y ~ c + a sin(sigma t + phase0) + b cos(sigma t + phase0) + free modes.

    t [s], y: samples (n,); sigma: the forcing frequency [rad/s]; omega_free: free-mode
    frequencies [rad/s] fitted beside it (the first scanned within +-``scan`` for the best
    fit), so that the free sloshing a start leaves does not pollute the forced part;
    phase0: the displacement's phase [rad]. Returns amplitude (units of y), phase_deg (of the
    forced part relative to the displacement sin(sigma t + phase0), in (-180, 180]),
    in_phase, quadrature, offset, free_mode_1_amplitude, free_mode_1_frequency_rad_s,
    residual_rms. ValueError for fewer samples than unknowns.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if len(t) < 3 + 2 * len(omega_free) + 2:
        raise ValueError(f"fit_forced_harmonic: {len(t)} samples are too few")
    best = None
    scales = np.linspace(1.0 - scan, 1.0 + scan, 81) if omega_free else [1.0]
    for scale in scales:
        cols = [np.ones_like(t), np.sin(sigma * t + phase0), np.cos(sigma * t + phase0)]
        for k, w in enumerate(omega_free):
            w = w * scale if k == 0 else w
            cols += [np.sin(w * t), np.cos(w * t)]
        a = np.stack(cols, axis=1)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        res = float(np.sqrt(np.mean((a @ coef - y) ** 2)))
        if best is None or res < best["residual_rms"]:
            best = {"residual_rms": res, "coef": coef, "scale": float(scale)}
    c = best["coef"]
    free = (float(math.hypot(c[3], c[4])), float(omega_free[0] * best["scale"])) if omega_free else (0.0, 0.0)
    return {"amplitude": float(math.hypot(c[1], c[2])), "in_phase": float(c[1]), "quadrature": float(c[2]),
            "phase_deg": float(math.degrees(math.atan2(c[2], c[1]))), "offset": float(c[0]),
            "free_mode_1_amplitude": free[0], "free_mode_1_frequency_rad_s": free[1],
            "residual_rms": best["residual_rms"]}
