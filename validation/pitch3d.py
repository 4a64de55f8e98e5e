"""Pitch-driven 3D sloshing against Akyildiz & Unal (2006).

Built-in case ``pitch-3d``: tank 0.92 x 0.46 x 0.62 m, 75 % fill, pitch
4 deg sin(2 t) about the bottom centre, 10 s. Pressure probes P2 (right wall,
0.17 m above the floor) and P8 (left wall, 0.45 m above the floor), at
mid-breadth on the wall surfaces, against the digitised experimental records
(validation/ref/akyildiz_unal2006_p2.csv, _p8.csv).

Figures: the SPH record interpolated to the experiment's sample times; RMS of
the difference [kPa] for P2 and P8, each relative to the mean level of the
experimental P2 record (3.227 kPa). Target: both within 10 %. Also reported:
the same after a 0.1 s moving average of the (noisy, coarse 3D) SPH record,
the mean difference (bias), the RMS after removing it, the correlation
coefficient and the ratio of the fluctuation amplitudes, and the hydrostatic
values rho g (d - z) of the nominal fill: the experimental P2 record's mean
lies 0.33 kPa (10.3 % of its mean) above rho g (0.465 - 0.17) = 2.894 kPa: a
bias of that order is in the level of the record, not in the dynamics. The P8
record shows where it comes from: while its sensor is dry (a third of each
period, the surface on the rising wall below it) it reads 0.24-0.26 kPa, not 0.
That dry reading is the record's zero offset (:func:`sensor_zero`); the check
is made against both records with it removed, and the raw figures are kept
beside it.

    python validation/pitch3d.py [--spacing DX] [--reuse]

Writes validation/results/pitch3d.json and pitch3d.png; the run goes to
runs/validation/pitch-3d*/.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from warp_isph.figures import save_figure, subplots  # noqa: E402

log = logging.getLogger("validation.pitch3d")

TARGET = 0.10
FILL, RHO, G = 0.465, 1000.0, 9.81
PROBES = {"P2": 0.17, "P8": 0.45}


SMOOTH_S = 0.1     # diagnostic only: a centred moving average of the SPH record over 0.1 s
OMEGA, THETA0, HALF_L = 2.0, np.radians(4.0), 0.46
DRY_MARGIN = 0.007  # [m]: P8 counts as dry where the quasi-static surface is this far below it


def quasi_static_left_elevation(t):
    """Surface elevation at the left wall [m], linear and quasi-static: the tilted plane
    -L/2 tan(theta) (positive pitch lowers the +x wall, so the left wall's level falls
    relative to the tank), amplified by 1 / (1 - (omega / omega_1)^2) (omega_1 = 5.55 rad/s,
    the first longitudinal mode of the 0.92 m tank at 0.465 m depth: 1.15 at omega = 2)."""
    k = np.pi / (2.0 * HALF_L)
    w1 = np.sqrt(G * k * np.tanh(k * FILL))
    return -HALF_L * np.tan(THETA0 * np.sin(OMEGA * t)) / (1.0 - (OMEGA / w1) ** 2)


def sensor_zero(ref_p8: dict) -> dict:
    """The record's zero offset [kPa], read from P8 where it is dry.

    P8 is 15 mm below the still surface on the wall that rises; for a third of each
    period the surface there lies below it (quasi-static elevation -37 mm sin(2t)), and the
    record is then flat at 0.24-0.26 kPa instead of 0: that flat reading is the sensor's
    zero. Its mean over the samples where the quasi-static surface is more than 7 mm below
    the sensor is the offset; the P2 record's mean, 0.33 kPa above rho g (0.465 - 0.17),
    carries an offset of the same size."""
    t = ref_p8["t_s"]
    dry = quasi_static_left_elevation(t) < (PROBES["P8"] - FILL) - DRY_MARGIN
    vals = ref_p8["p_kPa"][dry]
    return {"zero_kPa": float(vals.mean()), "spread_kPa": [float(vals.min()), float(vals.max())],
            "dry_samples": int(dry.sum()), "dry_times_s": [float(v) for v in t[dry]],
            "method": "mean of the P8 record where the quasi-static linear surface lies more than "
                      f"{1000 * DRY_MARGIN:g} mm below the sensor (dry sensor)"}


def smooth(t, p, width: float = SMOOTH_S):
    n = max(1, int(round(width / (t[1] - t[0]))))
    if n % 2 == 0:
        n += 1
    pad = np.pad(p, n // 2, mode="edge")
    return np.convolve(pad, np.ones(n) / n, mode="valid")


def compare(t_sph, p_sph, t_exp, p_exp, p2_mean: float) -> dict:
    smoothed = np.interp(t_exp, t_sph, smooth(t_sph, p_sph))
    d_s = smoothed - p_exp
    sph = np.interp(t_exp, t_sph, p_sph)
    d = sph - p_exp
    rms = float(np.sqrt(np.mean(d**2)))
    bias = float(np.mean(d))
    rms_unbiased = float(np.sqrt(np.mean((d - bias) ** 2)))
    fe, fs = p_exp - p_exp.mean(), sph - sph.mean()
    return {"rms_diff_kPa": rms, "rms_diff_rel_P2_mean": rms / p2_mean,
            "bias_kPa": bias, "rms_diff_without_bias_kPa": rms_unbiased,
            "rms_diff_without_bias_rel_P2_mean": rms_unbiased / p2_mean,
            "correlation": float(np.dot(fe, fs) / np.sqrt(np.dot(fe, fe) * np.dot(fs, fs))),
            "fluctuation_std_ratio_sph_over_exp": float(fs.std() / fe.std()),
            "sph_mean_kPa": float(sph.mean()), "exp_mean_kPa": float(p_exp.mean()),
            "sph_min_max_kPa": [float(sph.min()), float(sph.max())],
            "exp_min_max_kPa": [float(p_exp.min()), float(p_exp.max())],
            "pass": bool(rms / p2_mean <= TARGET),
            "diagnostic_smoothed": {"window_s": SMOOTH_S,
                                    "rms_diff_kPa": float(np.sqrt(np.mean(d_s**2))),
                                    "rms_diff_rel_P2_mean": float(np.sqrt(np.mean(d_s**2)) / p2_mean),
                                    "rms_diff_without_bias_rel_P2_mean":
                                        float(np.sqrt(np.mean((d_s - d_s.mean()) ** 2)) / p2_mean),
                                    "correlation": float(np.corrcoef(smoothed, p_exp)[0, 1])},
            "sph_record_noise_kPa": float(np.std(p_sph[t_sph > 0.5] - smooth(t_sph, p_sph)[t_sph > 0.5]))}


def figure(t, rec: dict, ref: dict, res: dict, spacing: float, path: Path, zero: float = 0.0) -> None:
    fig, ax = subplots(2, 1, figsize=(11, 7), sharex=True)
    for a, name in zip(ax, PROBES):
        r = res[name]
        a.plot(t, rec[name] / 1000.0, "r-", lw=0.7, label=f"warp_isph, dx = {1000 * spacing:.1f} mm")
        a.plot(t, smooth(t, rec[name]) / 1000.0, "b-", lw=1.2,
               label=f"warp_isph, {SMOOTH_S:g} s moving average (diagnostic)")
        a.plot(ref[name]["t_s"], ref[name]["p_kPa"], "ko", ms=4, label="Akyildiz & Unal 2006 (digitised)")
        if zero:
            a.plot(ref[name]["t_s"], ref[name]["p_kPa"] - zero, "ko", mfc="none", ms=5,
                   label=f"the same less its dry-sensor zero, {zero:.3f} kPa")
        a.axhline(RHO * G * (FILL - PROBES[name]) / 1000.0, color="0.5", ls=":", lw=1,
                  label="rho g (0.465 m - z), nominal fill")
        a.set_ylabel("p [kPa]")
        a.set_title(f"{name} ({'right' if name == 'P2' else 'left'} wall, z = {PROBES[name]} m): "
              f"RMS diff {r['rms_diff_kPa']:.3f} kPa = {100 * r['rms_diff_rel_P2_mean']:.1f} % of the P2 mean "
              f"(target {100 * TARGET:g} %); bias {r['bias_kPa']:+.3f} kPa (record less its zero)", fontsize=9)
        a.legend(fontsize=8, loc="lower right" if name == "P2" else "upper left")
        a.grid(alpha=0.3)
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Pitch 4 deg sin(2 t), 0.92 x 0.46 x 0.62 m tank, 75 % fill")
    save_figure(fig, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=None, help="particle spacing [m] (default: the case's)")
    p.add_argument("--reuse", action="store_true")
    common.add_variant_options(p)
    args = common.start(p, argv)
    t0 = time.perf_counter()
    over = ([] if args.spacing is None else [f"numerics.spacing={args.spacing}"]) + args.extra
    name = "pitch-3d" if args.spacing is None else f"pitch-3d-{args.spacing:g}"
    if args.tag:
        name += f"-{args.tag}"
    out, summ, wall = common.run("pitch-3d", over, name, args.reuse)
    pr = common.read_csv(out / "probes.csv")
    ref = {n: common.read_ref(f"akyildiz_unal2006_{n.lower()}.csv") for n in PROBES}
    p2_mean = float(ref["P2"]["p_kPa"].mean())
    res = {n: compare(pr["time"], pr[n] / 1000.0, ref[n]["t_s"], ref[n]["p_kPa"], p2_mean) for n in PROBES}
    zero = sensor_zero(ref["P8"])
    p2_mean_zc = p2_mean - zero["zero_kPa"]
    zc = {n: compare(pr["time"], pr[n] / 1000.0, ref[n]["t_s"], ref[n]["p_kPa"] - zero["zero_kPa"], p2_mean_zc)
          for n in PROBES}
    still = common.still_water_probes("pitch-3d", over)
    for n in PROBES:
        r = res[n]
        log.info("%s: RMS diff %.3f kPa = %.1f %% of the P2 mean; bias %+.3f kPa; without bias %.1f %%; corr %.3f",
                 n, r["rms_diff_kPa"], 100 * r["rms_diff_rel_P2_mean"], r["bias_kPa"],
                 100 * r["rms_diff_without_bias_rel_P2_mean"], r["correlation"])
        r["hydrostatic_nominal_kPa"] = RHO * G * (FILL - PROBES[n]) / 1000.0
        r["sph_still_water_kPa"] = still[n] / 1000.0
        z = zc[n]
        log.info("%s, record zero-corrected (-%.3f kPa): RMS diff %.3f kPa = %.1f %% of the corrected P2 mean; "
                 "bias %+.3f kPa; corr %.3f", n, zero["zero_kPa"], z["rms_diff_kPa"], 100 * z["rms_diff_rel_P2_mean"],
                 z["bias_kPa"], z["correlation"])
    result = {
        "case": "pitch-3d", "reference": "Akyildiz & Unal 2006, digitised",
         "spacing_m": summ["spacing_m"], "fluid_particles": summ["fluid_particles"],
        "wall_particles": summ["wall_particles"], "steps": summ["steps"], "wall_time_s": wall,
        "run_folder": str(out.relative_to(common.ROOT)),
        "P2_exp_mean_kPa": p2_mean, "target_rel_P2_mean": TARGET,
        "lattice_fill_m": None, **res,
        "data_note": "the experimental P2 mean is 0.333 kPa above rho g (0.465 - 0.17), and P8 reads "
                     "0.24-0.26 kPa, not 0, while its sensor is dry: an offset of the record's zero",
        "sensor_zero": zero,
        "zero_corrected": {"P2_exp_mean_kPa": p2_mean_zc, **zc,
                           "passed": bool(all(zc[n]["pass"] for n in PROBES))},
    }
    from warp_isph.case import Case

    dx = Case.load("pitch-3d", over).data["numerics"]["spacing"]
    # the builder keeps the lattice layers whose centres (k + 1/2) dx lie below the fill height
    result["lattice_fill_m"] = float(np.ceil(FILL / dx - 0.5 - 1e-12) * dx)
    result["passed_raw_record"] = bool(all(res[n]["pass"] for n in PROBES))
    # the check: against the record with its zero offset removed (raw figures kept beside it)
    result["passed"] = result["zero_corrected"]["passed"]
    result["script_wall_time_s"] = time.perf_counter() - t0
    result["overrides"] = over
    stem = "pitch3d" + ("" if args.spacing is None else f"_{1000 * args.spacing:.3g}mm") + (f"_{args.tag}" if args.tag else "")
    path = common.write_result(stem, result)
    figure(pr["time"], pr, ref, zc, summ["spacing_m"], common.RESULTS / f"{stem}.png", zero["zero_kPa"])
    log.info("wrote %s; passed = %s", path, result["passed"])
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
