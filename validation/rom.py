"""The reduced-order tank of ``sway-sloshing`` (5 mm) against linear theory and against SPH.

1. ``warp-isph rom sway-sloshing``: mode 1's frequency (target: within 1 % of linear theory)
   and modal mass (5 %), its damping ratio with its uncertainty, its height.
2. The ROM replayed on SPH runs it was not identified from, sway at sigma/omega_1 = 0.5, 0.9, 1.5
   (ramped over 2 periods, 6 periods): the RMS of (ROM - SPH) fy after the first two periods over
   the SPH's RMS there (target 5 %), raw and against the SPH force smoothed over 5 % of a period
   (the step-to-step pressure noise of the SPH loads). The amplitudes give each run the same
   linear first-mode response, that of A = 1.5 % of the depth at 0.9 (the response goes as
   A r^2 / |1 - r^2|, r = sigma/omega_1): 28.8, 2.25 and 5.3 mm. At 2.25 mm everywhere, also
   reported, the waves at 0.5 and 1.5 are 13 and 2.4 times smaller than at 0.9 (0.1-0.4 mm, a
   few % of the particle spacing), and the SPH's load noise is a large part of the difference.
   And a slow sway (period 10 T1, A = 5 cm): the fy amplitude at the forcing frequency against
   -m_l a (target 2 %) for SPH and ROM.
3. The tank on a spring, coupled in libcosimpy: the ship of ``ship_sway.py`` (an FMU), a mass
   M = m_l on a sway spring tuned to omega_1 with the liquid frozen, an initial displacement of
   1.5 mm, 15 s in fixed 1 ms steps; the ship carries the liquid's rigid mass and takes the
   tank FMU's sway force less its rigid-liquid inertia -m_l a (the sloshing part) as its input.
   The two coupled frequencies with the SPH tank FMU and with the ROM FMU (``warp-isph fmu
   --rom``), target within 1 %.

    python validation/rom.py [--workers 2]

Writes validation/results/rom.json and rom.png (the identification figure) and rom_spring.png.
"""

from __future__ import annotations

import argparse
import logging
import math
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from warp_isph.figures import save_figure, subplots  # noqa: E402

log = logging.getLogger("validation.rom")

CHECK_RATIOS = (0.5, 0.9, 1.5)
WAVE_RATIO = 0.9            # the checks' amplitudes: the linear first-mode response of the forced amplitude here
SLOW_PERIODS, SLOW_AMPLITUDE = 10.0, 0.05
SPRING_T_END, SPRING_STEP, SPRING_X0 = 15.0, 0.001, 0.0015
# the coupling step: with 10 ms the explicit coupling's lag of a step makes the tuned system grow
# 100-fold in 15 s (both tanks alike: the ROM's sway 1.5 -> 230 mm); with 1 ms by 17 %


def identification(workers: int) -> tuple[dict, Path]:
    from warp_isph.rom_identify import identify

    out = common.runs_of_this_code("rom_sway")
    data = identify("sway-sloshing", out, workers=workers, progress=False)
    shutil.copyfile(out / "rom.png", common.result_path("rom", ".png"))
    return data, out


def check_amplitude(base: float, ratio: float) -> float:
    """The sway amplitude [m, to 0.01 mm] at sigma/omega_1 = ``ratio`` whose steady linear
    first-mode response (A r^2 / |1 - r^2|) equals that of ``base`` at WAVE_RATIO."""
    def response(r: float) -> float:
        return r * r / abs(1.0 - r * r)
    return round(base * response(WAVE_RATIO) / response(ratio), 5)


def checks(data: dict, out: Path, workers: int) -> dict:
    from warp_isph.analysis import fit_forced_harmonic
    from warp_isph.case import Case
    from warp_isph.rom import RomSpec
    from warp_isph.rom_identify import check_runs
    from warp_isph.sweep import run_sweep
    from warp_isph.sweep_results import read_table

    spec = RomSpec.read(out / "rom.json")
    t1 = 2.0 * math.pi / data["theory"]["modes"][0]["omega"]
    periods = [round(t1 / r, 7) for r in CHECK_RATIOS]
    base = float(Case.load(str(out / "forced.toml")).data["motion"]["amplitude"])
    results = []
    for name, amplitudes in (("check_wave", [check_amplitude(base, r) for r in CHECK_RATIOS]),
                             ("check", [base] * len(CHECK_RATIOS))):
        sweep = [("motion.period", periods), ("numerics.end_time", [round(6 * p, 4) for p in periods])]
        if name == "check_wave":
            sweep.append(("motion.amplitude", amplitudes))
        run_sweep(str(out / "forced.toml"), sweep, out / name, zipped=True, workers=workers, progress=False)
        table = read_table(out / name / "sweep.csv")
        results += [{"sigma_over_omega1": t1 / p, "amplitude_m": a, "equal_response": name == "check_wave",
                     "rms_difference_over_rms": rep["rms_difference_over_rms"],
                     "rms_difference_over_rms_smoothed": rep["rms_difference_over_rms_smoothed"],
                     "sph_fy_amp": row.get("fy_amp")}
                    for p, a, rep, row in zip(periods, amplitudes, check_runs(spec, out / name, spec.axis), table)]
    # slow sway: 10 T1, A = 5 cm (the surface tilts by A sigma^2 / g = 0.2 %), a quarter-period ramp,
    # 1.5 periods, fitted after half a period: the rigid liquid's -m_l a (x 1.007 from the modes)
    slow = round(SLOW_PERIODS * t1, 7)
    run_sweep(str(out / "forced.toml"), [("motion.amplitude", [SLOW_AMPLITUDE])], out / "slow",
              overrides=[f"motion.period={slow}", f"numerics.end_time={round(1.5 * slow, 4)}",
                         "motion.ramp_periods=0.25"], workers=workers, progress=False)
    rep = check_runs(spec, out / "slow", spec.axis)[0]
    t, sigma = np.array(rep["time"]), 2.0 * math.pi / slow
    sel = t >= 0.5 * slow
    rigid = spec.liquid_mass * sigma ** 2 * SLOW_AMPLITUDE
    fit = {k: fit_forced_harmonic(t[sel], np.array(rep[k])[sel], sigma, [])["amplitude"] for k in ("sph", "rom")}
    results.append({"sigma_over_omega1": t1 / slow, "slow": True, "amplitude_m": SLOW_AMPLITUDE,
                    "minus_m_a_amp": rigid, "sph_error_vs_minus_m_a": fit["sph"] / rigid - 1.0,
                    "rom_error_vs_minus_m_a": fit["rom"] / rigid - 1.0,
                    "rms_difference_over_rms": rep["rms_difference_over_rms"],
                    "rms_difference_over_rms_smoothed": rep["rms_difference_over_rms_smoothed"]})
    return {"runs": results}


def spring(spec_path: Path, out_dir: Path) -> dict:
    """The ship of ``ship_sway.py`` coupled in libcosimpy (fixed SPRING_STEP steps) to the SPH tank FMU
    and to the ROM FMU of ``spec_path``: the ship's sway records."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from warp_isph.adapters.fmi import build_fmu, build_script_fmu
    from warp_isph.adapters.rom_fmu import build_rom_fmu
    from warp_isph.rom import RomSpec

    spec = RomSpec.read(spec_path)
    mass = spec.liquid_mass
    w1 = spec.modes[0]["omega"]
    total = 2.0 * mass                           # ship M = m_l: the liquid is half of the mass on the spring
    k = total * w1 ** 2                          # tuned: the system with the liquid frozen sways at omega_1
    build = out_dir / "spring"
    build.mkdir(parents=True, exist_ok=True)
    ship = build_script_fmu(Path(__file__).resolve().parent / "ship_sway.py", build / "ShipSway.fmu",
                            {"mass": "kg/m", "carried_mass": "kg/m", "stiffness": "N/m2", "x0": "m", "max_substep": "s",
                             "tank_fy": "N/m", "sway": "m", "sway_vel": "m/s", "sway_acc": "m/s2"},
                            unit_definitions={"kg/m": {"kg": 1, "m": -1}, "N/m2": {"kg": 1, "m": -1, "s": -2}})
    tanks = {"rom": build_rom_fmu(spec_path, build / "tank_rom.fmu"),
             "sph": build_fmu("sway-sloshing", build / "tank_sph.fmu")}
    log_output_level(CosimLogLevel.ERROR)
    out = {}
    for name, fmu in tanks.items():
        ex = CosimExecution.from_step_size(int(round(SPRING_STEP * 1e9)))
        si = ex.add_local_slave(CosimLocalSlave(fmu_path=str(ship), instance_name="ship"))
        ti = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="tank"))
        vs = {v.name.decode(): v.reference for v in ex.slave_variables(si)}
        vt = {v.name.decode(): v.reference for v in ex.slave_variables(ti)}
        for var, value in (("mass", mass), ("carried_mass", mass), ("stiffness", k), ("x0", SPRING_X0)):
            ex.real_initial_value(si, vs[var], value)
        ex.boolean_initial_value(ti, vt["include_static"], False)
        for var in ("sway", "sway_vel", "sway_acc"):
            ex.connect_real_variables(si, vs[var], ti, vt[var])
        ex.connect_real_variables(ti, vt["fy"], si, vs["tank_fy"])
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        xs = []
        for _ in range(int(round(SPRING_T_END / SPRING_STEP))):
            if not ex.step(1):
                raise SystemExit(f"error: the libcosimpy run with the {name} tank failed")
            xs.append(obs.last_real_values(si, [vs["sway"]])[0])
        out[name] = np.array(xs)
    t = SPRING_STEP * (np.arange(len(out["rom"])) + 1)
    freqs = {name: _two_frequencies(t, x, w1) for name, x in out.items()}
    _spring_figure(t, out, common.result_path("rom_spring", ".png"))
    return {"ship_mass": mass, "spring": k, "x0_m": SPRING_X0, "t_end_s": SPRING_T_END, "step_s": SPRING_STEP,
            "frequencies_rad_s": freqs,
            "difference": [freqs["rom"][i] / freqs["sph"][i] - 1.0 for i in range(2)]}


def _two_frequencies(t: np.ndarray, x: np.ndarray, w1: float) -> list[float]:
    """The two coupled frequencies: the two largest peaks of the zero-padded spectrum (refined
    by a parabola through the peak bins)."""
    n = 1 << int(math.ceil(math.log2(len(x) * 16)))
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x)), n))
    w = 2.0 * math.pi * np.fft.rfftfreq(n, t[1] - t[0])
    band = (w > 0.3 * w1) & (w < 2.0 * w1)
    idx = np.where(band)[0]
    peaks = [i for i in idx[1:-1] if spec[i] > spec[i - 1] and spec[i] >= spec[i + 1]]
    peaks = sorted(sorted(peaks, key=lambda i: -spec[i])[:2])
    out = []
    for i in peaks:
        a, b, c = spec[i - 1], spec[i], spec[i + 1]
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        out.append(float(w[i] + shift * (w[1] - w[0])))
    return out


def _spring_figure(t, out, path) -> None:
    fig, ax = subplots(figsize=(9, 3.5))
    ax.plot(t, 1e3 * out["sph"], "C1-", lw=1.0, label="SPH tank")
    ax.plot(t, 1e3 * out["rom"], "C0--", lw=1.0, label="ROM")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ship sway [mm]")
    ax.set_title("sway-sloshing tank on a spring (M = m_l, tuned to omega_1)")
    ax.legend()
    ax.grid(alpha=0.3)
    save_figure(fig, path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    args = common.start(p, argv)
    data, out = identification(args.workers)
    m1, th = data["modes"][0], data["theory"]["modes"][0]
    ident = {"omega": m1["omega"], "omega_theory": th["omega"], "omega_error": m1["omega"] / th["omega"] - 1.0,
             "mass": m1["mass"], "mass_theory": th["mass"], "mass_error": m1["mass"] / th["mass"] - 1.0,
             "damping_ratio": m1["damping_ratio"],
             "damping_ratio_uncertainty": data["identification"]["decay"]["damping_ratio_uncertainty"],
             "height": m1["height"], "height_theory": th["height"]}
    log.info("mode 1: omega %+.2f %%, mass %+.2f %% vs theory; damping ratio %.4f +- %.4f; height %.4f m (theory "
             "%.4f)", 100 * ident["omega_error"], 100 * ident["mass_error"], ident["damping_ratio"],
             ident["damping_ratio_uncertainty"], ident["height"], ident["height_theory"])
    chk = checks(data, out, args.workers)
    for r in chk["runs"]:
        log.info("sigma/omega1 %.2f%s: ROM vs SPH fy RMS %.1f %% (SPH smoothed: %.1f %%)%s", r["sigma_over_omega1"],
                 f", A = {1e3 * r['amplitude_m']:.2f} mm", 100 * r["rms_difference_over_rms"],
                 100 * r["rms_difference_over_rms_smoothed"],
                 f"; vs -m_l a: SPH {100 * r['sph_error_vs_minus_m_a']:+.2f} %, ROM "
                 f"{100 * r['rom_error_vs_minus_m_a']:+.2f} %" if r.get("slow") else "")
    spr = spring(out / "rom.json", out)
    log.info("tank on a spring: frequencies SPH %s, ROM %s rad/s (differences %s)", spr["frequencies_rad_s"]["sph"],
             spr["frequencies_rad_s"]["rom"], [f"{100 * d:+.2f} %" for d in spr["difference"]])
    common.write_result("rom", {"case": "sway-sloshing", "spacing_m": 0.005, "identification": ident,
                                "checks": chk, "spring": spr,
                                "targets": {"omega": 0.01, "mass": 0.05, "rms": 0.05, "slow": 0.02, "spring": 0.01}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
