"""Dam break (Martin & Moyce 1952, square column a = 0.1 m): surge-front position.

Reference: ref/martin_moyce_1952.csv (Martin & Moyce 1952, their table). Target:
front within 5 % of the experiment for T = t sqrt(g/a) < 2.5.
The front is the largest x of the fluid particles on or near the floor
(z < a/2) plus half a spacing, measured from the back wall.

    python validation/dam_break.py [--spacing 0.002]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from common import RESULTS, read_ref, write_result


from warp_isph.case import Case
from warp_isph.runner import Simulation

A, G, L = 0.1, 9.81, 0.6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spacing", type=float, default=0.002)
    args = ap.parse_args()
    case = Case.load("dam-break", [f"numerics.spacing={args.spacing}", "numerics.end_time=0.35"])
    sim = Simulation(case)
    nf = sim.model.n_fluid
    T, Z = [], []
    k = 0
    scale = math.sqrt(A / G)
    while sim.time < 3.0 * scale:
        k += 1
        sim.advance(k * 0.002)
        sim.check()
        x = sim.state.particle_x.numpy()[:nf]
        low = x[:, 2] < 0.5 * A
        front = float(np.max(x[low, 0])) + 0.5 * args.spacing + 0.5 * L
        T.append(sim.time / scale)
        Z.append(front / A)
    T, Z = np.array(T), np.array(Z)
    ref = read_ref("martin_moyce_1952.csv")
    sel = ref["T"] < 2.5
    z_sim = np.interp(ref["T"][sel], T, Z)
    rel = z_sim / ref["Z"][sel] - 1.0
    result = {"spacing_m": args.spacing, "fluid_particles": nf, "steps": sim.steps,
              "max_relative_error_T_below_2.5": float(np.max(np.abs(rel))),
              "mean_relative_error_T_below_2.5": float(np.mean(rel)),
              "within_5pct": bool(np.max(np.abs(rel)) < 0.05),
              "points": [{"T": float(t), "Z_exp": float(ze), "Z_sim": float(zs)}
                         for t, ze, zs in zip(ref["T"][sel], ref["Z"][sel], z_sim)]}
    path = write_result("dam_break", result)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(T, Z, label=f"warp_isph, spacing {args.spacing} m")
    ax.plot(ref["T"], ref["Z"], "ko", ms=4, label="Martin & Moyce (1952)")
    ax.axvline(2.5, color="0.7", ls=":")
    ax.set_xlabel("T = t sqrt(g/a)")
    ax.set_ylabel("Z = x_front / a")
    ax.set_title(f"Dam break: max error for T < 2.5: {100 * result['max_relative_error_T_below_2.5']:.1f} %")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(RESULTS / "dam_break.png", dpi=110)
    print(path, {k: v for k, v in result.items() if k != "points"})


if __name__ == "__main__":
    main()
