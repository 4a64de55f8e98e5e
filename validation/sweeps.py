"""Two sweeps through ``warp_isph.sweep`` (a 2-worker LocalCluster):

1. ``sway-sloshing`` (L = 0.57 m, h = 0.15 m, A = 5 mm, 5 mm spacing) forced at
   sigma/omega_1 = 0.5, 0.7, 0.85, 0.95, 1.05, 1.2, 1.5, the sine ramped in over 2 forcing
   periods and run for 6 periods: the horizontal force amplitude at the forcing frequency
   (fitted over the last 3 periods with the free modes 1 and 3) against Faltinsen's (1978)
   linear steady force F = m_l sigma^2 A |1 + sum ...|. Target: within 5 % at 0.5, 0.7,
   0.85, 1.2 and 1.5; 0.95 and 1.05 (near resonance, where linear theory grows without
   bound and the 6 periods are not steady) reported only.
2. ``cosine-sloshing`` (the seed case) at 4, 2 and 1 mm: the observed order of convergence
   (Richardson) of the period error and of the amplitude loss per period.

    python validation/sweeps.py [--workers 2]

Writes validation/results/sway_rao.json + sway_rao.png and seed_convergence.json +
seed_convergence.png; the sweeps go to runs/validation/sweeps/ (rerunning the same commit reuses
their completed points; runs of other code are removed first).
"""

from __future__ import annotations

import argparse
import logging
import math
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from warp_isph.analysis import linear_period, linear_sway_force_ratio  # noqa: E402

log = logging.getLogger("validation.sweeps")

L, DEPTH, AMP, RHO, G = 0.57, 0.15, 0.005, 1000.0, 9.81
RATIOS = (0.5, 0.7, 0.85, 0.95, 1.05, 1.2, 1.5)
REPORTED_ONLY = (0.95, 1.05)
RAMP_PERIODS, RUN_PERIODS = 2, 6
TARGET = 0.05
SPACINGS = (0.004, 0.002, 0.001)


def sway_rao(workers: int) -> dict:
    from warp_isph.sweep import run_sweep

    t1 = linear_period(L, DEPTH, G)
    periods = [round(t1 / r, 7) for r in RATIOS]
    ends = [round(RUN_PERIODS * T, 2) for T in periods]
    out = common.runs_of_this_code("sweeps") / "sway_rao"
    rows = run_sweep("sway-sloshing", [("motion.period", periods), ("numerics.end_time", ends)], out,
                     overrides=[f"motion.ramp_periods={RAMP_PERIODS}", "output.report=false"], zipped=True,
                     workers=workers, progress=False)
    w1 = 2.0 * math.pi / t1
    points = []
    for r, row in zip(RATIOS, rows):
        sigma = w1 * r
        theory = RHO * L * DEPTH * sigma ** 2 * AMP * abs(linear_sway_force_ratio(sigma, L, DEPTH, G))
        sph = row.get("fy_amp", math.nan)
        points.append({"sigma_over_omega1": r, "status": row["status"], "fy_amp_N_per_m": sph,
                       "fy_phase_deg": row.get("fy_phase", math.nan), "faltinsen_N_per_m": theory,
                       "error": sph / theory - 1.0, "judged": r not in REPORTED_ONLY})
    judged = [p for p in points if p["judged"]]
    shutil.copyfile(out / "rao.png", common.result_path("sway_rao", ".png"))
    return {"case": "sway-sloshing", "reference": "Faltinsen 1978 linear steady force", "spacing_m": 0.005,
            "amplitude_m": AMP, "ramp_periods": RAMP_PERIODS, "run_periods": RUN_PERIODS, "fit_periods": 3,
            "target": TARGET, "points": points,
            "max_abs_error_judged": max(abs(p["error"]) for p in judged),
            "met": all(abs(p["error"]) <= TARGET for p in judged)}


def seed_convergence(workers: int) -> dict:
    from warp_isph.sweep import run_sweep
    from warp_isph.sweep_results import observed_orders

    out = common.runs_of_this_code("sweeps") / "seed_convergence"
    rows = run_sweep("cosine-sloshing", [("numerics.spacing", list(SPACINGS))], out,
                     overrides=["output.report=false"], workers=workers, progress=False)
    orders = observed_orders(rows, ["numerics.spacing"], ["period_error_vs_third_order", "loss_per_period"])
    shutil.copyfile(out / "convergence.png", common.result_path("seed_convergence", ".png"))
    return {"case": "cosine-sloshing", "points": [{k: r.get(k) for k in ("numerics.spacing", "status", "period_s",
                                                                         "period_error_vs_third_order",
                                                                         "loss_per_period", "wall_time_s")}
                                                  for r in rows],
            "observed_orders": orders}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    args = common.start(p, argv)
    rao = sway_rao(args.workers)
    for pt in rao["points"]:
        log.info("sway sigma/omega1 %.2f: fy %.4g N/m, Faltinsen %.4g N/m, %+.1f %%%s", pt["sigma_over_omega1"],
                 pt["fy_amp_N_per_m"], pt["faltinsen_N_per_m"], 100 * pt["error"],
                 "" if pt["judged"] else " (reported only)")
    log.info("sway RAO: max |error| %.1f %% over the judged points (target %.0f %%): %s",
             100 * rao["max_abs_error_judged"], 100 * TARGET, "met" if rao["met"] else "NOT met")
    conv = seed_convergence(args.workers)
    for pt in conv["points"]:
        log.info("seed %.3g m: period error %+.3f %%, loss %.3f %%/period", pt["numerics.spacing"],
                 100 * pt["period_error_vs_third_order"], 100 * pt["loss_per_period"])
    for line in conv["observed_orders"]:
        log.info("%s", line)
    common.write_result("sway_rao", rao)
    common.write_result("seed_convergence", conv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
