"""Load noise against the pressure solve's stopping rule: how much the tank loads jitter, and what
a tighter solve costs.

The ``sway-sloshing`` tank (5 mm, 3420 fluid particles) swayed at sigma = 0.9 omega_1, A = 2.25 mm
(1.5 % of the depth), ramped over 2 periods, for ``--t-end`` seconds, the loads read every 10 ms:
for each preconditioner and ``numerics.ppe_density_tolerance`` (0 = the relative residual alone), the RMS of the
high-frequency part of the horizontal force fy and of the vertical force fz (each less its 0.1 s
moving average: what no sloshing mode below 31 rad/s explains; after the first second) [N/m], the
RMS of fy itself, and the CG iterations and the wall time per step (one thread). The solve's
other rule, the relative residual 1e-6, stays.

Usage: ``python benchmarks/load_noise.py [--t-end 3] [--runs jacobi:1e-5,multigrid:1e-5,...]``;
writes ``benchmarks/results/load_noise.json``. Force of the liquid on the tank, tank axes
(y along the sway, z up), per metre of the 2D section.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from common import RESULTS, git_state, processor, quiet_warp, write_json  # benchmarks/common.py

WINDOW_S = 0.1   # the moving average taken out: the high-frequency part is what varies faster
SETTINGS = ["numerics.threads=1", "motion.amplitude=0.00225", "motion.period=1.1524454", "motion.ramp_periods=2"]


def high_pass(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` less its centred ``n``-sample moving average, the ends (n samples each) left out."""
    avg = np.convolve(a, np.ones(n) / n, mode="same")
    return (a - avg)[n:-n]


def run(preconditioner: str, tolerance: float, t_end: float, interval: float = 0.01) -> dict:
    from warp_isph.case import Case
    from warp_isph.simulation import Simulation

    case = Case.load("sway-sloshing", SETTINGS + [f"numerics.ppe_density_tolerance={tolerance}",
                                                  f'numerics.ppe_preconditioner="{preconditioner}"'])
    sim = Simulation(case, device="cpu")
    t, fy, fz = [], [], []
    start = time.perf_counter()
    k = 0
    while sim.time < t_end - 1e-9:
        k += 1
        sim.advance(k * interval)
        loads = sim.loads()
        t.append(sim.time)
        fy.append(loads.force[1])
        fz.append(loads.force[2])
    wall = time.perf_counter() - start
    t, fy, fz = np.array(t), np.array(fy), np.array(fz)
    late = t > 1.0
    n = int(round(WINDOW_S / interval))
    stats = sim.solver.stats()
    return {"ppe_preconditioner": preconditioner, "ppe_density_tolerance": tolerance,
            "fy_high_frequency_rms_N_per_m": float(high_pass(fy[late], n).std()),
            "fz_high_frequency_rms_N_per_m": float(high_pass(fz[late], n).std()),
            "fy_rms_N_per_m": float(fy[late].std()),
            "cg_iterations_per_step": float(stats["iterations_mean"]),
            "steps": int(sim.steps), "wall_ms_per_step": 1e3 * wall / max(sim.steps, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-end", type=float, default=3.0, help="simulated time of each run [s] (default 3)")
    p.add_argument("--runs", default="jacobi:1e-5,jacobi:1e-6,jacobi:1e-7,jacobi:0,multigrid:1e-5,multigrid:1e-6,"
                                     "multigrid:0",
                   help="PRECONDITIONER:DENSITY_TOLERANCE pairs, comma-separated (default: Jacobi at 1e-5, 1e-6, "
                        "1e-7 and 0, the multigrid at 1e-5, 1e-6 and 0: the CPU's default solve)")
    p.add_argument("--json", type=Path, default=RESULTS / "load_noise.json")
    args = p.parse_args(argv)
    quiet_warp()
    rows = []
    for item in args.runs.split(","):
        pre, tol = item.split(":")
        rows.append(run(pre, float(tol), args.t_end))
        r = rows[-1]
        print(f"{pre}, density tolerance {float(tol):g}: fy high-frequency RMS "
              f"{r['fy_high_frequency_rms_N_per_m']:.3f} N/m, "
              f"fz {r['fz_high_frequency_rms_N_per_m']:.3f} N/m (fy RMS {r['fy_rms_N_per_m']:.2f}); "
              f"{r['cg_iterations_per_step']:.1f} CG iterations, {r['wall_ms_per_step']:.1f} ms per step", flush=True)
    write_json(args.json, {
        "description": __doc__.splitlines()[0],
        "case": "sway-sloshing, 5 mm; " + ", ".join(SETTINGS),
        "frames": "force of the liquid on the tank, tank axes (y along the sway, z up), N per metre of section",
        "t_end_s": args.t_end, "high_pass_window_s": WINDOW_S, "weight_N_per_m": 0.57 * 0.15 * 1000.0 * 9.81,
        "machine": {"processor": processor(), **git_state()}, "runs": rows})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
