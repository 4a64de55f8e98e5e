"""Still water (the wall model's check): pressure against depth, vertical force against weight.

Theory: p = rho g (H - z); the vertical force of
the liquid on the tank is minus its weight. Targets: pressure within 2 % of
rho g d after settling, vertical wall force = weight within 1 %, the pressure on
the side walls (probes at 10-90 % of the depth, every 10 ms over the second half
of the run) within 1 % RMS of rho g (H - z), no particle inside a wall and no
wall-crossing safeguard correction, free-surface flags only on the top layers.

    python validation/hydrostatic.py [--spacing 0.002]
"""

from __future__ import annotations

import argparse

import numpy as np

from common import RESULTS, write_result

from warp_isph.case import Case
from warp_isph.probes import PressureProbe, ProbeSet
from warp_isph.runner import Simulation

G, RHO = 9.81, 1000.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spacing", type=float, default=0.002)
    ap.add_argument("--end", type=float, default=1.0)
    args = ap.parse_args()
    sim = Simulation(Case.load("hydrostatic", [f"numerics.spacing={args.spacing}", f"numerics.end_time={args.end}"]))
    m = sim.model
    half = 0.5 * m.tank.size[0]
    zs = m.still_water_level * np.arange(1, 10) / 10.0
    walls = [PressureProbe(f"w{s}{k}", (side * half, 0.0, z)) for s, side in (("l", -1.0), ("r", 1.0))
             for k, z in enumerate(zs)]
    wall_probes = ProbeSet(sim.solver, pressures=walls)
    exact = np.array([RHO * G * (m.still_water_level - pr.position[2]) for pr in walls])
    t, fz, pw = [], [], []
    k = 0
    while sim.time < args.end - 1e-9:
        k += 1
        sim.advance(k * 0.01)
        sim.check()
        t.append(sim.time)
        fz.append(sim.solver.loads().force[2])
        pw.append(list(wall_probes.evaluate(sim.state).values()))
    t, fz, pw = np.array(t), np.array(fz), np.array(pw)
    nf = m.n_fluid
    x = sim.state.particle_x.numpy()[:nf]
    p = sim.state.particle_p.numpy()[:nf]
    depth = m.still_water_level - x[:, 2]
    deep = (depth > 0.25 * m.still_water_level) & (np.abs(x[:, 0]) < 0.05 - 2 * m.h)
    rel = p[deep] / (RHO * G * depth[deep]) - 1.0
    weight = m.liquid_mass * G
    late = t > 0.5 * args.end
    wall_err = pw[late] - exact[None, :]
    flags = sim.solver.free_surface_flags() != 0
    result = {
        "spacing_m": args.spacing, "fluid_particles": nf,
        "pressure_mean_relative_error": float(np.mean(rel)),
        "pressure_p90_abs_relative_error": float(np.percentile(np.abs(rel), 90)),
        "vertical_force_over_weight": float(np.mean(fz[late]) / -weight),
        "vertical_force_std_over_weight": float(np.std(fz[late]) / weight),
        "wall_pressure_rms_relative_error": float(np.sqrt(np.mean(wall_err**2)) / np.sqrt(np.mean(exact**2))),
        "wall_pressure_mean_relative_error": float(np.mean(wall_err) / np.mean(exact)),
        "particles_inside_walls": int(np.sum((np.abs(x[:, 0]) > 0.05) | (x[:, 2] < 0.0))),
        "wall_crossings_safeguarded": sim.solver.stats()["wall_crossings"],
        "deepest_free_surface_flag_below_surface_in_spacings":
            float(np.max(depth[flags]) / args.spacing) if flags.any() else None,
    }
    result["checks"] = {
        "pressure_within_2pct": abs(result["pressure_mean_relative_error"]) < 0.02,
        "force_equals_weight_within_1pct": abs(result["vertical_force_over_weight"] - 1.0) < 0.01,
        "wall_pressure_within_1pct_rms": result["wall_pressure_rms_relative_error"] < 0.01,
        "no_particle_in_a_wall": result["particles_inside_walls"] == 0,
        "no_wall_crossing_correction": result["wall_crossings_safeguarded"] == 0,
        "surface_flags_on_top_layers": (result["deepest_free_surface_flag_below_surface_in_spacings"] or 0) < 3.0,
    }
    print(result)
    path = write_result("hydrostatic", result)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(p / 1e3, x[:, 2], ".", ms=2, label="particles")
    zz = np.linspace(0, m.still_water_level, 10)
    axes[0].plot(RHO * G * (m.still_water_level - zz) / 1e3, zz, "k-", label="rho g (H - z)")
    axes[0].set_xlabel("pressure [kPa]")
    axes[0].set_ylabel("z [m]")
    axes[0].legend()
    axes[1].plot(t, fz / -weight)
    axes[1].axhline(1.0, color="k", lw=0.8)
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("-fz / weight")
    fig.suptitle(f"Hydrostatic tank, spacing {args.spacing} m")
    fig.tight_layout()
    fig.savefig(RESULTS / "hydrostatic.png", dpi=110)
    print(path)


if __name__ == "__main__":
    main()
