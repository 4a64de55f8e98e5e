"""Still water over a long run: the spurious velocities and the drift of the load.

The built-in ``hydrostatic`` case (tank 0.1 m x 0.065 m, depth d = 0.05 m,
nu = 1e-4 m^2/s) at rest for ``--end`` seconds (default 30). Every 0.1 s: the
fastest fluid particle's speed and the vertical force on the tank. After the
first 3 s of settling (the lattice the run starts from is not the scheme's
discrete rest state; at 5 mm its start-up motion has died out by about 3 s):
the median and the peak of that speed against sqrt(g d) and the time of the
peak, and the drift of the vertical force (its mean over the last 2 s against
its mean over the 2 s after settling). Targets: the peak below 1 % of
sqrt(g d) at 5 mm and falling with the spacing; the drift below 0.1 %.
Spurious velocities are load noise in every coupled run.

    python validation/still_water.py [--spacings 0.005,0.0025] [--end 30]

Writes validation/results/still_water.json.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from common import write_result

from warp_isph.case import Case
from warp_isph.runner import Simulation

G = 9.81
SAMPLE = 0.1        # [s]
SETTLE = 3.0        # [s]


def still_water(spacing: float, end: float) -> dict:
    sim = Simulation(Case.load("hydrostatic", [f"numerics.spacing={spacing}", f"numerics.end_time={end}"]))
    nf, d = sim.model.n_fluid, sim.model.still_water_level
    t, vmax, fz = [], [], []
    k = 0
    while sim.time < end - 1e-9:
        k += 1
        sim.advance(k * SAMPLE)
        sim.check()
        v = sim.state.particle_v.numpy()[:nf]
        t.append(sim.time)
        vmax.append(float(np.max(np.linalg.norm(v, axis=1))))
        fz.append(float(sim.loads().force[2]))
    t, vmax, fz = np.array(t), np.array(vmax), np.array(fz)
    c = math.sqrt(G * d)
    late = t > SETTLE
    early_fz = np.mean(fz[(t > SETTLE) & (t < SETTLE + 2.0)])
    drift = float(np.mean(fz[t > end - 2.0]) / early_fz - 1.0)
    out = {"spacing_m": spacing, "fluid_particles": nf, "steps": sim.steps, "sqrt_g_d_m_s": c,
           "speed_peak_m_s": float(vmax[late].max()), "speed_median_m_s": float(np.median(vmax[late])),
           "speed_peak_over_sqrt_gd": float(vmax[late].max() / c),
           "speed_peak_time_s": float(t[late][np.argmax(vmax[late])]),
           "speed_median_over_sqrt_gd": float(np.median(vmax[late]) / c),
           "speed_peak_last_5s_m_s": float(vmax[t > end - 5.0].max()),
           "vertical_force_drift": drift, "weight_N_per_m": sim.model.liquid_mass * G,
           "vertical_force_mean_over_weight": float(-np.mean(fz[late]) / (sim.model.liquid_mass * G))}
    print(f"{spacing * 1e3:g} mm: fastest particle median {out['speed_median_m_s'] * 1e3:.1f} mm/s "
          f"({out['speed_median_over_sqrt_gd'] * 100:.2f} % of sqrt(g d)), peak {out['speed_peak_m_s'] * 1e3:.1f} mm/s "
          f"({out['speed_peak_over_sqrt_gd'] * 100:.2f} %); vertical force drift {drift * 100:+.3f} %", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacings", default="0.005,0.0025")
    ap.add_argument("--end", type=float, default=30.0)
    args = ap.parse_args()
    runs = [still_water(float(s), args.end) for s in args.spacings.split(",")]
    coarse = max(runs, key=lambda r: r["spacing_m"])
    checks = {
        "peak_under_1pct_at_coarsest": coarse["speed_peak_over_sqrt_gd"] < 0.01,
        "peak_falls_with_spacing": all(a["speed_peak_m_s"] > b["speed_peak_m_s"]
                                       for a, b in zip(runs, runs[1:])),
        "drift_under_0.1pct": all(abs(r["vertical_force_drift"]) < 0.001 for r in runs),
    }
    write_result("still_water", {
        "case": "hydrostatic (built in), at rest", "end_time_s": args.end, "sample_s": SAMPLE, "settle_s": SETTLE,
        "frames": "tank frame, z up; speeds in the tank frame; vertical force of the liquid on the tank",
        "targets": {"speed_peak_over_sqrt_gd": 0.01, "vertical_force_drift": 0.001},
        "runs": runs, "checks": checks, "passed": all(checks.values())})
    print(checks)
    raise SystemExit(0 if all(checks.values()) else 1)


if __name__ == "__main__":
    main()
