"""Free sloshing: period and numerical damping of a standing wave, the seed's tank and others.

Each run is the built-in ``cosine-sloshing`` case (inviscid: every amplitude loss is
numerical) with its tank, depth, amplitude and spacing set from the command line: a
first-mode cosine surface released from rest. Period and loss per period come from
the damped-harmonic fit of the liquid's centre of gravity along the tank (``cog_x``
in loads.csv, :func:`warp_isph.analysis.free_sloshing_fit`, the figure ``warp-isph
run`` prints); the wave probes' fits are kept beside it. Theory: Tadjbakhsh & Keller
(1960) third-order period (ref/sloshing_theory.csv tabulates it for the seed tank).

Groups (``--groups``, default all):
    seed     the seed tank (0.1 m x 0.065 m, depth 0.05 m, a = 5 mm), 2D at 4, 2, 1 mm:
             the loss and |period error| should fall with the spacing (observed order);
    seed3d   the same tank extruded 0.02 m in y, 2.5 mm;
    tanks    other tanks at 2 mm (L, depth, amplitude in TANKS);
    scheme   the seed's own recipe (numerics.scheme = "seed") at 2 and 1 mm, beside.

    python validation/free_sloshing.py [--groups seed,tanks] [--reuse]

Writes validation/results/free_sloshing.json and .png.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

import common
from warp_isph.analysis import free_sloshing_fit, third_order_period
from warp_isph.figures import save_figure, subplots

SEED = {"L": 0.1, "H": 0.065, "depth": 0.05, "a": 0.005}
# other tanks: shallower than deep water and deeper (k h = 1.26, 3.1), larger and smaller,
# amplitudes a/L of 2-4 %; all fit Tadjbakhsh & Keller's expansion (away from k h = 1.058,
# where its correction changes sign)
TANKS = [
    {"name": "wide", "L": 0.2, "H": 0.14, "depth": 0.08, "a": 0.004},
    {"name": "deep", "L": 0.06, "H": 0.1, "depth": 0.06, "a": 0.002},
]
TARGETS = {"seed_1mm_period": 0.003, "seed_1mm_loss": 0.01, "seed_1mm_volume": 0.001, "seed_2mm_loss": 0.02,
           "seed_4mm_loss": 0.04, "seed3d_loss": 0.03, "seed3d_period": 0.005, "seed3d_volume": 0.003,
           "tank_period": 0.01, "tank_loss": 0.02}
log = logging.getLogger("validation.free_sloshing")


def overrides(tank: dict, spacing: float, scheme: str = "default", ly: float | None = None) -> list[str]:
    L, H, d, a = tank["L"], tank["H"], tank["depth"], tank["a"]
    T3 = third_order_period(L, d, a)
    size = f"[{L}, {ly}, {H}]" if ly else f"[{L}, {H}]"
    pos = (lambda x: f"[{x}, 0.0]") if ly else (lambda x: f"[{x}]")
    x = round(0.45 * L, 6)
    return [f"tank.size={size}", f"fluid.fill_height={d}", f"fluid.surface_amplitude={a}",
            f"numerics.spacing={spacing}", f"numerics.end_time={round(4.0 * T3, 4)}", f'numerics.scheme="{scheme}"',
            f"output.probes=[{{name='left', position={pos(-x)}}}, {{name='right', position={pos(x)}}}]"]


def one(label: str, tank: dict, spacing: float, reuse: bool, scheme: str = "default", ly=None) -> dict:
    name = f"free-{label.replace(' ', '_')}"
    out, s, wall = common.run("cosine-sloshing", overrides(tank, spacing, scheme, ly), name, reuse)
    loads = common.read_csv(out / "loads.csv")
    probes = common.read_csv(out / "probes.csv")
    from warp_isph.case import Case

    case = Case.load("cosine-sloshing", overrides(tank, spacing, scheme, ly))
    hist = {"time": loads["time"], "cog_x": loads["cog_x"], "cog_y": loads["cog_y"],
            **{k: v for k, v in probes.items() if k != "time"}}
    fit = free_sloshing_fit(case.data, hist)
    row = {"label": label, "scheme": scheme, "tank": tank, "spacing_m": spacing, "dimension": 3 if ly else 2,
           "fluid_particles": s["fluid_particles"], "steps": s["steps"], "wall_time_s": wall,
           "max_volume_change": s["max_volume_change"], "wall_crossings_safeguarded": s["wall_crossings_safeguarded"],
           **{k: v for k, v in fit.items() if k != "fit"}}
    row["record"] = {"time": loads["time"][1:].tolist(), "cog_x": loads["cog_x"][1:].tolist()}
    log.info("%-22s period %+.3f %%, loss %.2f %%/period, volume %.3f %%, %d particles, %.0f s", label,
             100 * row["period_error_vs_third_order"], 100 * row["amplitude_loss_per_period"],
             100 * row["max_volume_change"], row["fluid_particles"], wall)
    return row


def order(rows: list[dict], key) -> float | None:
    """Observed order of convergence of |key| over the spacings (least squares in log-log)."""
    h = np.array([r["spacing_m"] for r in rows])
    e = np.array([abs(key(r)) for r in rows])
    if len(h) < 2 or np.any(e <= 0.0):
        return None
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", default="seed,seed3d,tanks,scheme")
    ap.add_argument("--reuse", action="store_true", help="reuse completed runs of this commit")
    args = common.start(ap)
    groups = args.groups.split(",")
    rows = []
    if "seed" in groups:
        rows += [one(f"seed {int(dx * 1e3)} mm", SEED, dx, args.reuse) for dx in (0.004, 0.002, 0.001)]
    if "seed3d" in groups:
        rows.append(one("seed 3D 2.5 mm", SEED, 0.0025, args.reuse, ly=0.02))
    if "tanks" in groups:
        rows += [one(f"{t['name']} 2 mm", t, 0.002, args.reuse) for t in TANKS]
    if "scheme" in groups:
        rows += [one(f"seed-scheme {int(dx * 1e3)} mm", SEED, dx, args.reuse, scheme="seed") for dx in (0.002, 0.001)]
    by = {r["label"]: r for r in rows}
    checks = {}
    if "seed 1 mm" in by:
        f = by["seed 1 mm"]
        checks["seed_1mm_period_within_0.3pct"] = abs(f["period_error_vs_third_order"]) < TARGETS["seed_1mm_period"]
        checks["seed_1mm_loss_under_1pct"] = f["amplitude_loss_per_period"] < TARGETS["seed_1mm_loss"]
        checks["seed_1mm_volume_under_0.1pct"] = f["max_volume_change"] < TARGETS["seed_1mm_volume"]
        checks["seed_2mm_loss_under_2pct"] = by["seed 2 mm"]["amplitude_loss_per_period"] < TARGETS["seed_2mm_loss"]
        checks["seed_4mm_loss_under_4pct"] = by["seed 4 mm"]["amplitude_loss_per_period"] < TARGETS["seed_4mm_loss"]
        conv = [by[f"seed {k} mm"] for k in (4, 2, 1)]
        checks["seed_loss_falls_with_spacing"] = bool(np.all(np.diff([r["amplitude_loss_per_period"] for r in conv]) < 0))
        checks["seed_period_error_falls_with_spacing"] = bool(
            np.all(np.diff([abs(r["period_error_vs_third_order"]) for r in conv]) < 0))
    if "seed 3D 2.5 mm" in by:
        f = by["seed 3D 2.5 mm"]
        checks["seed3d_loss_under_3pct"] = f["amplitude_loss_per_period"] < TARGETS["seed3d_loss"]
        checks["seed3d_period_within_0.5pct"] = abs(f["period_error_vs_third_order"]) < TARGETS["seed3d_period"]
        checks["seed3d_volume_under_0.3pct"] = f["max_volume_change"] < TARGETS["seed3d_volume"]
    for t in TANKS:
        if f"{t['name']} 2 mm" in by:
            f = by[f"{t['name']} 2 mm"]
            checks[f"{t['name']}_period_within_1pct"] = abs(f["period_error_vs_third_order"]) < TARGETS["tank_period"]
            checks[f"{t['name']}_loss_under_2pct"] = f["amplitude_loss_per_period"] < TARGETS["tank_loss"]
    seed_rows = [by[f"seed {k} mm"] for k in (4, 2, 1) if f"seed {k} mm" in by]
    result = {
        "reference": "Tadjbakhsh & Keller (1960) third-order period; inviscid: any loss is numerical",
        "measure": "damped-harmonic fit of the liquid's centre of gravity along the tank (cog_x)",
        "targets": TARGETS, "checks": checks,
        "observed_order": {"loss": order(seed_rows, lambda r: r["amplitude_loss_per_period"]),
                           "period_error": order(seed_rows, lambda r: r["period_error_vs_third_order"])},
        "runs": [{k: v for k, v in r.items() if k != "record"} for r in rows],
    }
    for r in rows:
        pr = ", ".join(f"{k} {100 * v['amplitude_loss_per_period']:.2f}" for k, v in r["probes"].items())
        print(f"{r['label']:22s} T {r['period_s']:.5f} s ({100 * r['period_error_vs_third_order']:+.3f} % vs "
              f"{r['period_third_order_s']:.5f} s), loss {100 * r['amplitude_loss_per_period']:.2f} %/period "
              f"(probes: {pr}), volume {100 * r['max_volume_change']:.3f} %, {r['fluid_particles']} particles, "
              f"{r['wall_time_s']:.0f} s")
    print("observed order:", result["observed_order"])
    print(checks)
    path = common.write_result("free_sloshing", result)
    figure(rows)
    print(path)
    return 0 if all(checks.values()) else 1


def figure(rows: list[dict]) -> None:
    fig, ax = subplots(figsize=(9, 5))
    for r in rows:
        t = np.asarray(r["record"]["time"])
        x = np.asarray(r["record"]["cog_x"])
        first = t <= r["period_third_order_s"]
        amp = max(float(np.max(np.abs(x[first] - np.mean(x)))), 1e-12)
        ax.plot(t / r["period_third_order_s"], (x - np.mean(x)) / amp,
                lw=0.9, label=f"{r['label']}: T {100 * r['period_error_vs_third_order']:+.2f} %, "
                              f"loss {100 * r['amplitude_loss_per_period']:.2f} %/period")
    ax.set_xlabel("t / T (third order)")
    ax.set_ylabel("cog_x about its mean / its first-period maximum")
    ax.set_title("Free sloshing: liquid centre of gravity (inviscid)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    save_figure(fig, common.result_path("free_sloshing", ".png"), dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
