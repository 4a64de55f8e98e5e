"""Seed benchmark (cosine sloshing, 0.1 m x 0.065 m tank): period, decay, volume; 2D and 3D.

Reference: Tadjbakhsh & Keller (1960) third-order period 0.37462 s at a = 5 mm
(ref/sloshing_theory.csv, from REFERENCE_DATA.md section 1); inviscid, so any
amplitude decay is numerical. Targets (issue 2): period within 1 % over at
least 3 periods, amplitude loss under 3 % per period, volume change under 1 %;
a 3D run (tank extruded in y) gives the same period within 1 %.

    python validation/seed_sloshing.py            # 1 mm 2D (cubic, Wendland), 2 mm, 2.5 mm 2D + 3D
    python validation/seed_sloshing.py --quick    # 2.5 mm 2D + 3D only
Writes validation/results/seed_sloshing.json and .png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from common import RESULTS, read_csv, read_ref, run, write_result

from warp_isph.analysis import fit_damped_harmonic, linear_period

L, H, A = 0.1, 0.05, 0.005


REUSE = False


def one(label: str, overrides: list[str], out: Path) -> dict:
    import json

    done = out / "summary.json"
    if REUSE and done.exists() and json.loads(done.read_text()).get("status") == "completed":
        summary = json.loads(done.read_text())        # --reuse: a finished run of this script
    else:
        summary = run("cosine-sloshing", overrides, out)
    probes = read_csv(out / "probes.csv")
    fit = fit_damped_harmonic(probes["time"], probes["left"], linear_period(L, H))
    ref = read_ref("sloshing_theory.csv")
    T3 = float(ref["T_s"][np.argmin(np.abs(ref["a_m"] - A))])
    return {
        "label": label, "overrides": overrides, "status": summary["status"],
        "fluid_particles": summary["fluid_particles"], "steps": summary["steps"],
        "wall_time_s": summary["wall_time_s"], "periods_fitted": float(probes["time"][-1] / fit["period"]),
        "period_s": fit["period"], "period_reference_s": T3, "period_error": fit["period"] / T3 - 1.0,
        "amplitude_loss_per_period": 1.0 - fit["amplitude_ratio_per_period"],
        "max_volume_change": summary["max_volume_change"], "max_density_error": summary["max_density_error"],
        "ppe_iterations_mean": summary["ppe_iterations_mean"],
        "record": {"time": probes["time"].tolist(), "left": probes["left"].tolist()},
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="runs/validation/seed")
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs in --out instead of rerunning")
    ap.add_argument("--end", type=float, default=1.5, help="simulated time of the 3D run [s]")
    args = ap.parse_args()
    global REUSE
    REUSE = args.reuse
    base = Path(args.out)
    runs = []
    if not args.quick:
        runs.append(one("2D 1 mm", [], base / "2d_1mm"))
        runs.append(one("2D 1 mm, Wendland C2", ['numerics.kernel="wendland"'], base / "2d_1mm_wendland"))
        runs.append(one("2D 2 mm", ["numerics.spacing=0.002"], base / "2d_2mm"))
    runs.append(one("2D 2.5 mm", ["numerics.spacing=0.0025"], base / "2d_2.5mm"))
    runs.append(one("3D 2.5 mm (Ly = 0.02 m)", ["numerics.spacing=0.0025", "tank.size=[0.1, 0.02, 0.065]",
                                               f"numerics.end_time={args.end}",
                                               "output.probes=[{name='left', position=[-0.045, 0.0]}, "
                                               "{name='right', position=[0.045, 0.0]}]"], base / "3d_2.5mm"))
    finest = runs[0]
    two_d = next(r for r in runs if r["label"] == "2D 2.5 mm")
    three_d = runs[-1]
    checks = {
        "period_within_1pct": abs(finest["period_error"]) < 0.01 and finest["periods_fitted"] >= 3,
        "amplitude_loss_under_3pct_per_period": finest["amplitude_loss_per_period"] < 0.03,
        "volume_change_under_1pct": finest["max_volume_change"] < 0.01,
        "3d_period_equals_2d_within_1pct": abs(three_d["period_s"] / two_d["period_s"] - 1.0) < 0.01,
    }
    result = {"reference": "Tadjbakhsh & Keller (1960), third order, a = 5 mm: 0.37462 s",
              "finest": finest["label"], "checks": checks,
              "runs": [{k: v for k, v in r.items() if k != "record"} for r in runs]}
    path = write_result("seed_sloshing", result)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for r in runs:
        ax.plot(r["record"]["time"], 1e3 * np.asarray(r["record"]["left"]),
                label=f"{r['label']}: T {r['period_s']:.5f} s ({100 * r['period_error']:+.2f} %), "
                      f"loss {100 * r['amplitude_loss_per_period']:.1f} %/period")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("elevation at the left probe (x = -0.045 m) [mm]")
    ax.set_title("Seed sloshing case; third-order period 0.37462 s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RESULTS / "seed_sloshing.png", dpi=110)
    print(path)
    for r in result["runs"]:
        print(f"{r['label']:28s} period {r['period_s']:.5f} s ({100 * r['period_error']:+.2f} %), "
              f"loss {100 * r['amplitude_loss_per_period']:.2f} %/period, volume {100 * r['max_volume_change']:.2f} %, "
              f"{r['fluid_particles']} particles, {r['wall_time_s']:.0f} s")
    print(checks)


if __name__ == "__main__":
    main()
