"""report.png: loads and probe elevations against time; for a cosine initial
surface also the measured period against linear and third-order theory."""

from __future__ import annotations

import numpy as np

from .analysis import fit_damped_harmonic, linear_period, third_order_period


def sloshing_period_check(case, history: dict) -> dict | None:
    """Fit the first wave probe's record; compare with theory (cosine start only)."""
    f = case.data["fluid"]
    probes = case.data["output"]["probes"]
    if f["surface"] != "cosine" or not probes or f["surface_mode"] != 1:
        return None
    name = probes[0]["name"]
    t = np.asarray(history["time"])
    y = np.asarray(history[name], dtype=np.float64)
    L, h, g = case.data["tank"]["size"][0], f["fill_height"], case.data["gravity"]
    T1 = linear_period(L, h, g)
    T3 = third_order_period(L, h, abs(f["surface_amplitude"]), g)
    if t[-1] < 1.5 * T1:
        return None
    fit = fit_damped_harmonic(t, y, T1)
    return {"period_probe": name, "period_fit_s": fit["period"], "period_linear_s": T1,
            "period_third_order_s": T3, "period_error_vs_third_order": fit["period"] / T3 - 1.0,
            "amplitude_ratio_per_period": fit["amplitude_ratio_per_period"], "fit": fit}


def write_report(case, sim, history: dict, path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(history["time"])
    per = " [N/m]" if sim.model.dim == 2 else " [N]"
    check = sloshing_period_check(case, history)
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    ax = axes[0]
    for c in ("fx", "fy", "fz"):
        ax.plot(t, history[c], label=c)
    ax.set_ylabel("force of liquid on tank" + per)
    ax.set_title(f"{case.name}: loads (tank frame, z up)")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    ax = axes[1]
    for p in sim.probes.waves:
        ax.plot(t, 1e3 * np.asarray(history[p.name]), label=f"{p.name} (at {', '.join(f'{c:g}' for c in p.position)} m)")
    if check is not None:
        fit = check["fit"]
        w = 2 * np.pi / fit["period"]
        ax.set_title(f"period: fit {fit['period']:.5f} s, linear {check['period_linear_s']:.5f} s, "
                     f"3rd order {check['period_third_order_s']:.5f} s "
                     f"({100 * check['period_error_vs_third_order']:+.2f} %); "
                     f"amplitude ratio / period {fit['amplitude_ratio_per_period']:.3f}", fontsize=9)
        model = 1e3 * (fit["offset"] + fit["amplitude"] * np.exp(-fit["decay_rate"] * t) * np.cos(w * t))
        ax.plot(t, model, "k:", lw=1, label="damped first-harmonic fit (phase free)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("surface elevation [mm]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out = {"report": str(path)}
    if check is not None:
        out["period_check"] = {k: v for k, v in check.items() if k != "fit"}
    return out
