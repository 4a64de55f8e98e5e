"""Forced sway against Faltinsen's (1978) linear solution.

Tank L = 0.57 m, depth h = 0.15 m, sway X(t) = A sin(sigma t), A = 5 mm
(built-in case ``sway-sloshing``, a y-z section: the tank frame's y is
Faltinsen's x, left wall at y = -L/2).

1. sigma = 0.583 omega_1 from rest, 8 s: the elevation at the left wave probe
   against the 200-mode linear series
       eta(x, t) = sum_i (4 L sigma_i^2 / (g i^2 pi^2)) A sigma / (sigma_i^2 - sigma^2)
                   [sigma_i sin(sigma_i t) - sigma sin(sigma t)] cos(k_i (x + L/2)),
   computed here (and checked against the tabulated wall values of
   validation/ref/faltinsen1978_sway_eta.csv) at the probe's position (5 % of
   L from the wall; the series at the wall itself is reported too). Targets:
   RMS(SPH - series) / RMS(series) < 10 % over 0-8 s; phase: the lag of the
   cross-correlation maximum within +-0.05 s (this script's criterion: under
   3 % of the forcing period, 5 % of T1). Beside it, what the linear series
   describes (:func:`linear_parts`): the probes' antisymmetric part, their
   symmetric part (the even modes of second order, absent from the series),
   and the liquid's centre of gravity along y against the series' integral
   (no probe), with its free first mode's frequency and damping fitted; the
   same at other amplitudes (``--amplitudes``, default 2.5 and 10 mm): a
   second-order part grows as A^2, a linear error stays the same fraction.
   And the probes against nonlinear potential flow of the same motion (a
   high-order spectral solution, :mod:`sway_hos`, with its resolution checks),
   which holds the second-order even modes and the odd modes' nonlinearity:
   at A = 5 mm it is itself ~10 % (RMS) from the linear series. The elevation
   passes on it: RMS(SPH - HOS) / RMS(HOS) < 10 % and the phase criterion;
   the difference from the linear series is reported beside it.
2. sigma = 0.5 omega_1, the same A (small: the wave is ~1.5 mm), ramped in
   over 2 forcing periods and run to 12.5 s: the horizontal force amplitude
   at the forcing frequency (least-squares fit of sin/cos at sigma plus the
   free first and third modes, over the 4 periods after the ramp) against
   the steady formula F = m_l sigma^2 A [1 + sum 8 tanh(k_i h) / (pi^3 i^3 h / L)
   sigma^2 / (sigma_i^2 - sigma^2)] (4.802 N/m). Target: within 5 %.

Start from rest: the solver's liquid starts at rest relative to the tank, so
the case gives the tank its initial velocity A sigma over a 17.8 ms C2 ramp
instead of Faltinsen's jump (see the case file). The linear response to the
motion actually prescribed (modal equations a_i'' + sigma_i^2 a_i = C_i X''(t),
integrated exactly) is computed as well and its difference from the series
reported: it is the part of the error that is the start, not the solver.

Force sign: warp_isph reports the force of the liquid on the tank; for a
rigid liquid that is -m_l X'' = m_l sigma^2 A sin(sigma t), the formula's sign.

    python validation/sway_sloshing.py [--reuse] [--spacing DX] [--amplitudes A1,A2]

Writes validation/results/sway_sloshing.json and sway_sloshing.png; the runs
go to runs/validation/ (``--reuse`` re-reads completed runs found there).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from sway_theory import (AMP, L, M_LIQUID, OMEGA_1, OMEGA_2, SIGMA_MODES, fit_damping, fit_free_mode,  # noqa: E402
                         linear_response, series_cog, series_eta, spectral_peak, steady_force_ratio)
from sway_hos import against_record  # noqa: E402
from warp_isph.analysis import fit_forced_harmonic  # noqa: E402
from warp_isph.figures import save_figure, subplots  # noqa: E402

log = logging.getLogger("validation.sway_sloshing")

PROBE_Y = -0.2565                   # the case's left probe, 0.05 L from the wall
RATIO_1, RATIO_2 = 0.583, 0.5
T_END_1 = 8.0
RAMP_PERIODS_2, FIT_PERIODS_2 = 2, 4
RMS_TARGET, LAG_TARGET, FORCE_TARGET = 0.10, 0.05, 0.03


def xcorr_lag(t, a, b, max_lag: float = 0.3) -> float:
    """Lag [s] (b later than a: positive) that maximises the correlation of b(t) with a(t - lag)."""
    dt = t[1] - t[0]
    n = int(round(max_lag / dt))
    lags = np.arange(-n, n + 1)
    c = np.array([np.dot(a[max(0, -k): len(a) - max(0, k)], b[max(0, k): len(b) - max(0, -k)]) for k in lags])
    j = int(np.argmax(c))
    frac = 0.0
    if 0 < j < len(c) - 1:
        den = c[j - 1] - 2.0 * c[j] + c[j + 1]
        frac = 0.5 * (c[j - 1] - c[j + 1]) / den if den != 0.0 else 0.0
    return float((lags[j] + frac) * dt)


def fit_forced_amplitude(t, f, sigma: float, omega_free: list[float]) -> dict:
    """Least squares f ~ c + a sin(sigma t) + b cos(sigma t) + free modes (the free first
    mode's frequency scanned +-10 %): :func:`warp_isph.analysis.fit_forced_harmonic`."""
    return fit_forced_harmonic(t, f, sigma, omega_free)


def check_reference() -> dict:
    ref_eta = common.read_ref("faltinsen1978_sway_eta.csv")
    ref_f = common.read_ref("faltinsen1978_sway_force.csv")
    eta = 1000.0 * series_eta(ref_eta["t_s"], RATIO_1 * OMEGA_1)
    ratio = np.array([steady_force_ratio(r * OMEGA_1) for r in ref_f["sigma_over_omega1"]])
    amp = M_LIQUID * (ref_f["sigma_over_omega1"] * OMEGA_1) ** 2 * AMP * ratio
    return {"omega_1_rad_s": OMEGA_1, "T1_s": 2.0 * math.pi / OMEGA_1,
            "eta_max_abs_diff_mm": float(np.max(np.abs(eta - ref_eta["eta_mm"]))),
            "force_ratio_max_abs_diff": float(np.max(np.abs(ratio - ref_f["force_ratio"]))),
            "force_amplitude_max_abs_diff_N_per_m": float(np.max(np.abs(amp - ref_f["amplitude_N_per_m"]))),
            "agrees_with_table": bool(np.max(np.abs(eta - ref_eta["eta_mm"])) < 1.5e-3
                                      and np.max(np.abs(ratio - ref_f["force_ratio"])) < 1e-5)}


def run_name(base: str, spacing: float, tag: str) -> str:
    name = base if spacing == 0.005 else f"{base}-{spacing:g}"
    return f"{name}-{tag}" if tag else name


def elevation_part(spacing: float, reuse: bool, extra: list[str] = (), tag: str = "") -> dict:
    from warp_isph.case import Case

    over = [f"numerics.spacing={spacing}", f"numerics.end_time={T_END_1}", *extra]
    out, summ, wall = common.run("sway-sloshing", over, run_name("sway-sloshing", spacing, tag), reuse)
    pr = common.read_csv(out / "probes.csv")
    t, eta_sph = pr["time"], pr["left"]
    # the probe's still-water reading (once the densities are the summation densities); see the note
    offsets = common.still_water_probes("sway-sloshing", over)
    offset = float(offsets["left"])
    offset_t0 = float(eta_sph[0])
    eta_sph = eta_sph - offset
    sigma = RATIO_1 * OMEGA_1
    x_probe = PROBE_Y + 0.5 * L
    eta_series = series_eta(t, sigma, x_probe)
    eta_wall = series_eta(t, sigma, 0.0)
    motion = Case.load("sway-sloshing", over).motion()
    t_lin, eta_lin, _ = linear_response(motion, T_END_1, x_probe)
    eta_lin = np.interp(t, t_lin, eta_lin)
    # the t = 0 frame is left out: there the particles still carry the lattice's reference
    # density and the probe reads without the still-water offset subtracted above
    ok = np.isfinite(eta_sph) & (t > 0.0)
    rms = lambda v: float(np.sqrt(np.mean(v[ok] ** 2)))  # noqa: E731
    rel = rms(eta_sph - eta_series) / rms(eta_series)
    lag = xcorr_lag(t[ok], eta_series[ok], eta_sph[ok])
    res = {
        "spacing_m": spacing, "fluid_particles": summ["fluid_particles"], "steps": summ["steps"],
        "wall_time_s": wall, "run_folder": str(out.relative_to(common.ROOT)), 
        "sigma_over_omega_1": RATIO_1, "sigma_rad_s": sigma, "amplitude_m": AMP, "t_end_s": T_END_1,
        "probe_y_m": PROBE_Y, "probe_still_water_offset_m": offset, "probe_reading_t0_m": offset_t0,
        "probe_offset_note": "subtracted: the wave probe's reading on still water after 3 steps (the colour "
                             "function uses the particles' summation density, deficient at the surface)",
        "rms_series_mm": 1000 * rms(eta_series), "rms_sph_mm": 1000 * rms(eta_sph),
        "rms_diff_mm": 1000 * rms(eta_sph - eta_series),
        "rms_diff_rel": rel,
        "rms_diff_rel_target": RMS_TARGET, "rms_pass": bool(rel < RMS_TARGET),
        "xcorr_lag_s": lag, "xcorr_lag_target_s": LAG_TARGET, "phase_pass": bool(abs(lag) <= LAG_TARGET),
        "max_abs_sph_mm": float(1000 * np.nanmax(np.abs(eta_sph))),
        "max_abs_series_mm": float(1000 * np.max(np.abs(eta_series))),
        "series_wall_vs_probe_rms_rel": rms(eta_wall - eta_series) / rms(eta_series),
        "ramped_start_linear_vs_series_rms_rel": rms(eta_lin - eta_series) / rms(eta_series),
        "sph_vs_ramped_start_linear_rms_rel": rms(eta_sph - eta_lin) / rms(eta_lin),
        "first_half_rms_diff_rel": None, "second_half_rms_diff_rel": None,
    }
    for name, sel in (("first_half_rms_diff_rel", t <= 0.5 * T_END_1), ("second_half_rms_diff_rel", t > 0.5 * T_END_1)):
        s = sel & ok
        res[name] = float(np.sqrt(np.mean((eta_sph[s] - eta_series[s]) ** 2)) / np.sqrt(np.mean(eta_series[s] ** 2)))
    res.update(linear_parts(out, pr, 0.5 * (offset + float(offsets["right"])), sigma, x_probe, AMP))
    nonlin, eta_hos, _ = against_record(motion, T_END_1, t, eta_sph, pr["right"] - float(offsets["right"]),
                                        x_probe, eta_series, checks=True)
    nonlin["rms_diff_rel_target"] = RMS_TARGET
    nonlin["rms_pass"] = bool(nonlin["rms_diff_rel"] < RMS_TARGET)
    res["nonlinear"] = nonlin
    anti = 0.5 * (pr["left"] - pr["right"])
    for name, sel in (("first_half", t <= 0.5 * T_END_1), ("second_half", t > 0.5 * T_END_1)):
        s = sel & ok
        ratio = np.sqrt(np.mean(eta_sph[s] ** 2) / np.mean(eta_series[s] ** 2))
        res[f"{name}_rms_ratio_sph_over_series"] = float(ratio)
    res["damped_series_fit"] = fit_damping(t[ok], anti[ok], sigma, x_probe)
    res["damped_series_fit_note"] = ("the antisymmetric SPH elevation against the series with its free modes damped "
                                     "(ratio zeta) and the first mode's frequency scaled: the solver's numerical "
                                     "damping and frequency error at this spacing")
    res["max_volume_change"] = summ.get("max_volume_change")
    res["wall_crossings_safeguarded"] = summ.get("wall_crossings_safeguarded")
    series = {"t": t, "sph": np.where(t > 0.0, eta_sph, np.nan), "series": eta_series, "wall": eta_wall,
              "linear_ramped": eta_lin, "hos": eta_hos}
    return {"summary": res, "series": series}


def linear_parts(out: Path, pr: dict, offset: float, sigma: float, x_probe: float, amp: float) -> dict:
    """The record against what the linear series describes. The series holds the odd modes alone,
    antisymmetric about the tank's centre: the probes' antisymmetric part (left - right) / 2 is its
    counterpart; their symmetric part (left + right) / 2, less the still-water offset, holds the
    even modes a swayed tank gets at second order (growing as amp^2) and the probes' common error;
    its spectrum says which (the share of its energy within 25 % of the first even mode's omega_2).
    The liquid's centre of gravity along y (loads.csv) is the series' integral counterpart, free of
    any probe: its difference from the series and a fit of its free first mode (frequency, damping)."""
    t = pr["time"]
    ok = np.isfinite(pr["left"]) & np.isfinite(pr["right"]) & (t > 0.0)
    rms = lambda v: float(np.sqrt(np.mean(v[ok] ** 2)))  # noqa: E731
    eta_series = series_eta(t, sigma, x_probe, amp=amp)
    anti = 0.5 * (pr["left"] - pr["right"])
    even = 0.5 * (pr["left"] + pr["right"]) - offset
    ld = common.read_csv(out / "loads.csv")
    tl, cog = ld["time"], ld["cog_y"] - ld["cog_y"][0]
    cog_series = series_cog(tl, sigma, amp)
    okl = tl > 0.0
    half = tl <= 0.5 * T_END_1
    rel = lambda a, b, m: float(np.sqrt(np.mean((a[m] - b[m]) ** 2) / np.mean(b[m] ** 2)))  # noqa: E731
    return {"amplitude_m": amp,
            "antisymmetric_rms_diff_rel": rms(anti - eta_series) / rms(eta_series),
            "antisymmetric_xcorr_lag_s": xcorr_lag(t[ok], eta_series[ok], anti[ok]),
            "symmetric_rms_mm": 1000 * rms(even), "symmetric_rms_rel_to_series": rms(even) / rms(eta_series),
            # second order: the first even mode (omega_2), forced near the sum of the forcing and the
            # free first mode's frequencies (sigma + omega_1 = 0.96 omega_2 here)
            "symmetric_spectrum": {**spectral_peak(t[ok], even[ok], (0.75 * OMEGA_2, 1.25 * OMEGA_2)),
                                   "omega_2_rad_s": OMEGA_2, "sigma_plus_omega_1_rad_s": sigma + OMEGA_1},
            "cog_rms_series_mm": 1000 * float(np.sqrt(np.mean(cog_series[okl] ** 2))),
            "cog_rms_diff_rel": rel(cog, cog_series, okl),
            "cog_first_half_rms_diff_rel": rel(cog, cog_series, okl & half),
            "cog_second_half_rms_diff_rel": rel(cog, cog_series, okl & ~half),
            "cog_free_mode_fit": fit_free_mode(tl[okl], cog[okl], sigma, amp)}


def amplitude_scan(spacing: float, amps: list[float], reuse: bool, extra: list[str], tag: str) -> list[dict]:
    """:func:`linear_parts` of the elevation run at other sway amplitudes (the same case otherwise),
    and the probes against the nonlinear reference of each amplitude (:mod:`sway_hos`)."""
    from warp_isph.case import Case

    rows = []
    sigma, x_probe = RATIO_1 * OMEGA_1, PROBE_Y + 0.5 * L
    for amp in amps:
        over = [f"numerics.spacing={spacing}", f"numerics.end_time={T_END_1}", f"motion.amplitude={amp}", *extra]
        out, summ, wall = common.run("sway-sloshing", over,
                                     run_name("sway-sloshing", spacing, f"A{1000 * amp:g}mm" + (f"-{tag}" if tag else "")),
                                     reuse)
        pr = common.read_csv(out / "probes.csv")
        offset = 0.5 * sum(float(v) for v in common.still_water_probes("sway-sloshing", over).values())
        row = linear_parts(out, pr, offset, sigma, x_probe, amp)
        motion = Case.load("sway-sloshing", over).motion()
        row["nonlinear"] = against_record(motion, T_END_1, pr["time"], pr["left"] - offset, pr["right"] - offset,
                                          x_probe, series_eta(pr["time"], sigma, x_probe, amp=amp))[0]
        row.update(wall_time_s=wall, wall_crossings_safeguarded=summ.get("wall_crossings_safeguarded"))
        rows.append(row)
    return rows


def force_part(spacing: float, reuse: bool, extra: list[str] = (), tag: str = "") -> dict:
    from warp_isph.case import Case

    sigma = RATIO_2 * OMEGA_1
    period = 2.0 * math.pi / sigma
    t_fit0 = RAMP_PERIODS_2 * period
    t_end = round(t_fit0 + FIT_PERIODS_2 * period + 0.05, 2)
    over = [f"numerics.spacing={spacing}", f"numerics.end_time={t_end}", f"motion.period={period:.9f}",
            f"motion.ramp_periods={RAMP_PERIODS_2}", "name=sway-sloshing-0.5", *extra]
    out, summ, wall = common.run("sway-sloshing", over, run_name("sway-sloshing-0.5", spacing, tag), reuse)
    ld = common.read_csv(out / "loads.csv")
    t, fy = ld["time"], ld["fy"]
    sel = t >= t_fit0
    free = [float(SIGMA_MODES[0]), float(SIGMA_MODES[1])]
    fit = fit_forced_amplitude(t[sel], fy[sel], sigma, free)
    steady = M_LIQUID * sigma**2 * AMP * steady_force_ratio(sigma)
    motion = Case.load("sway-sloshing", over).motion()
    t_lin, _, f_lin = linear_response(motion, t_end, 0.0, dt=5.0e-4)
    sel_lin = t_lin >= t_fit0
    fit_lin = fit_forced_amplitude(t_lin[sel_lin], f_lin[sel_lin], sigma, free)
    rel = fit["amplitude"] / steady - 1.0
    res = {
        "spacing_m": spacing, "fluid_particles": summ["fluid_particles"], "steps": summ["steps"],
        "wall_time_s": wall, "run_folder": str(out.relative_to(common.ROOT)), 
        "sigma_over_omega_1": RATIO_2, "sigma_rad_s": sigma, "period_s": period, "amplitude_m": AMP,
        "ramp_periods": RAMP_PERIODS_2, "fit_window_s": [t_fit0, t_end], "t_end_s": t_end,
        "steady_formula_amplitude_N_per_m": steady,
        "steady_formula_ratio": steady_force_ratio(sigma),
        "sph_fit": fit,
        "sph_amplitude_N_per_m": fit["amplitude"],
        "sph_amplitude_rel_error": rel, "target_rel": FORCE_TARGET, "force_pass": bool(abs(rel) <= FORCE_TARGET),
        "fit_method_check_on_linear_response": {"amplitude_N_per_m": fit_lin["amplitude"],
                                                "rel_error_vs_steady": fit_lin["amplitude"] / steady - 1.0,
                                                "phase_deg": fit_lin["phase_deg"]},
        "max_volume_change": summ.get("max_volume_change"),
    }
    return {"summary": res, "series": {"t": t, "fy": fy, "t_lin": t_lin, "f_lin": f_lin, "fit": fit,
                                       "sigma": sigma, "t_fit0": t_fit0}}


def figure(el: dict, fo: dict, path: Path) -> None:
    fig, ax = subplots(2, 1, figsize=(12, 7.5))
    s, e = el["series"], el["summary"]
    ax[0].plot(s["t"], 1000 * s["series"], "k-", lw=1.2, label="Faltinsen linear series (200 modes), at the probe")
    ax[0].plot(s["t"], 1000 * s["linear_ramped"], "c--", lw=0.8, label="linear, the case's ramped start")
    ax[0].plot(s["t"], 1000 * s["hos"], "b-", lw=0.8,
               label=f"nonlinear potential flow (HOS): warp_isph differs by {100 * e['nonlinear']['rms_diff_rel']:.1f} %")
    ax[0].plot(s["t"], 1000 * s["sph"], "r-", lw=1.0, label=f"warp_isph, dx = {1000 * e['spacing_m']:g} mm")
    ax[0].set(xlabel="t [s]", ylabel="eta [mm]",
              title=f"sigma/omega_1 = {RATIO_1}: elevation 5 % of L from the left wall\nRMS diff from nonlinear "
                    f"potential flow {100 * e['nonlinear']['rms_diff_rel']:.1f} % (target < {100 * RMS_TARGET:g} %), "
                    f"from the linear series {100 * e['rms_diff_rel']:.1f} %; lag {1000 * e['xcorr_lag_s']:.0f} ms")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[0].grid(alpha=0.3)
    f, fs = fo["series"], fo["summary"]
    sig, c = f["sigma"], f["fit"]
    ax[1].plot(f["t_lin"], f["f_lin"], "k-", lw=0.8, label="linear modal response (same motion)")
    ax[1].plot(f["t"], f["fy"], "r-", lw=0.8, label="warp_isph F_y (liquid on tank)")
    tt = f["t"][f["t"] >= f["t_fit0"]]
    ax[1].plot(tt, c["in_phase"] * np.sin(sig * tt) + c["quadrature"] * np.cos(sig * tt) + c["offset"], "b--",
               lw=1.0, label=f"fitted forced part: {c['amplitude']:.3f} N/m")
    st = fs["steady_formula_amplitude_N_per_m"]
    ax[1].plot(tt, st * np.sin(sig * tt), "g:", lw=1.2, label=f"steady formula: {st:.3f} N/m")
    ax[1].axvline(f["t_fit0"], color="0.5", ls=":")
    ax[1].set(xlabel="t [s]", ylabel="F_y [N/m]",
              title=f"sigma/omega_1 = {RATIO_2}: horizontal force; amplitude error "
                    f"{100 * fs['sph_amplitude_rel_error']:+.2f} % (target +-{100 * FORCE_TARGET:g} %)")
    ax[1].legend(fontsize=8, loc="upper left")
    ax[1].grid(alpha=0.3)
    fig.suptitle("Forced sway, L = 0.57 m, h = 0.15 m, A = 5 mm (tank frame y = Faltinsen's x)")
    save_figure(fig, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=0.005, help="particle spacing [m] (default: the case's 5 mm)")
    p.add_argument("--reuse", action="store_true", help="analyse completed runs in runs/validation/")
    p.add_argument("--skip-force", action="store_true", help="only the elevation run")
    p.add_argument("--amplitudes", default="0.0025,0.01",
                   help="other sway amplitudes [m] of the elevation run, comma list ('' for none)")
    common.add_variant_options(p)
    args = common.start(p, argv)
    t0 = time.perf_counter()
    ref = check_reference()
    log.info("series check against the table: max |d eta| = %.2e mm, max |d ratio| = %.2e",
             ref["eta_max_abs_diff_mm"], ref["force_ratio_max_abs_diff"])
    el = elevation_part(args.spacing, args.reuse, args.extra, args.tag)
    e = el["summary"]
    log.info("elevation: RMS diff %.1f %% of the series' RMS, lag %.0f ms", 100 * e["rms_diff_rel"],
             1000 * e["xcorr_lag_s"])
    result = {"case": "sway-sloshing", "reference": "Faltinsen 1978 linear; nonlinear potential flow (HOS, sway_hos.py)",
              "frames": "tank frame y-z section; sway along +y; force of the liquid on the tank, tank axes",
              "reference_check": ref, "elevation": e}
    log.info("elevation against nonlinear potential flow (HOS): RMS diff %.1f %% (the reference itself is "
             "%.1f %% from the linear series)", 100 * e["nonlinear"]["rms_diff_rel"],
             100 * e["nonlinear"]["reference_vs_series_rms_rel"])
    # the elevation passes against the nonlinear reference: at A = 5 mm the converged potential-flow
    # solution itself is ~10 % (RMS) from the linear series, the target's size
    passed = ref["agrees_with_table"] and e["nonlinear"]["rms_pass"] and e["phase_pass"]
    amps = [float(a) for a in args.amplitudes.split(",") if a.strip()]
    if amps:
        result["amplitude_scan"] = scan = amplitude_scan(args.spacing, amps, args.reuse, args.extra, args.tag)
        for r in scan:
            sp = r["symmetric_spectrum"]
            log.info("A = %g mm: antisymmetric part %.1f %%, symmetric part %.3f mm RMS (%.0f %% of it near "
                     "omega_2 = %.2f rad/s, peak %.2f), centre of gravity %.1f %%; mode 1 %+.2f %%, zeta %.4f; "
                     "left probe against the HOS %.1f %% (symmetric part %.3f mm, the HOS's %.3f mm)",
                     1000 * r["amplitude_m"], 100 * r["antisymmetric_rms_diff_rel"], r["symmetric_rms_mm"],
                     100 * sp["band_energy_share"], sp["omega_2_rad_s"], sp["peak_rad_s"], 100 * r["cog_rms_diff_rel"],
                     100 * (r["cog_free_mode_fit"]["mode_1_frequency_ratio"] - 1), r["cog_free_mode_fit"]["zeta"],
                     100 * r["nonlinear"]["rms_diff_rel"], r["nonlinear"]["symmetric_rms_mm"],
                     r["nonlinear"]["reference_symmetric_rms_mm"])
    fo = None
    if not args.skip_force:
        fo = force_part(args.spacing, args.reuse, args.extra, args.tag)
        f = fo["summary"]
        log.info("force: SPH %.3f N/m against %.3f N/m (%+.2f %%); the fit on the linear response gives %+.3f %%",
                 f["sph_amplitude_N_per_m"], f["steady_formula_amplitude_N_per_m"], 100 * f["sph_amplitude_rel_error"],
                 100 * f["fit_method_check_on_linear_response"]["rel_error_vs_steady"])
        result["force"] = f
        passed = passed and f["force_pass"]
    result["passed"] = bool(passed)
    result["spacing_m"] = args.spacing
    result["script_wall_time_s"] = time.perf_counter() - t0
    name = "sway_sloshing" if args.spacing == 0.005 and fo is not None else f"sway_sloshing_{1000 * args.spacing:g}mm"
    if args.tag:
        name += f"_{args.tag}"
    result["overrides"] = args.extra
    path = common.write_result(name, result)
    if fo is not None:
        figure(el, fo, common.RESULTS / f"{name}.png")
    log.info("wrote %s; passed = %s", path, passed)
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
