"""report.png: loads and probe elevations against time; for a free-sloshing run also the
centre of gravity's fitted period and decay against linear and third-order theory."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from .analysis import free_sloshing_fit
from .figures import save_figure, subplots

if TYPE_CHECKING:
    from pathlib import Path

    from .case import Case
    from .runner import Simulation


def write_report(case: Case, sim: Simulation, history: Mapping[str, Sequence[float]], path: str | Path) -> dict[str, str]:
    """Draw report.png at ``path``: forces [N] (2D: [N/m]) and wave-probe elevations [mm]
    against time [s], and the free-sloshing fit (:func:`free_sloshing_fit`) when one applies.
    ``history``: output columns by name. Returns ``{"report": str(path)}``; raises ImportError
    without matplotlib, KeyError for a missing column.
    """
    t = np.asarray(history["time"])
    per = " [N/m]" if sim.model.dim == 2 else " [N]"
    check = free_sloshing_fit(case.data, history)
    fig, axes = subplots(3 if check else 2, 1, figsize=(9, 9 if check else 7), sharex=True)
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
    ax.set_ylabel("surface elevation [mm]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    if check is not None:
        fit = check["fit"]
        ax = axes[2]
        w = 2 * np.pi / fit["period"]
        m = check["measure"]
        ax.plot(t[1:], 1e3 * np.asarray(history[m])[1:], label=f"{m} (liquid centre of gravity)")
        model = 1e3 * (fit["offset"] + fit["amplitude"] * np.exp(-fit["decay_rate"] * t) * np.cos(w * t - fit["phase"]))
        ax.plot(t, model, "k:", lw=1, label="damped first-harmonic fit")
        ax.set_title(f"{m}: period {fit['period']:.5f} s, linear {check['period_linear_s']:.5f} s, "
                     f"3rd order {check['period_third_order_s']:.5f} s "
                     f"({100 * check['period_error_vs_third_order']:+.2f} %); "
                     f"amplitude loss {100 * check['amplitude_loss_per_period']:.2f} % per period", fontsize=9)
        ax.set_ylabel(f"{m} [mm]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    ax.set_xlabel("time [s]")
    save_figure(fig, path, dpi=110)
    return {"report": str(path)}
