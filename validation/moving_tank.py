"""Moving-tank validation: uniform constant acceleration and Galilean invariance.

1. Constant horizontal acceleration: a 2D x-z tank, L = 0.1 m,
   H = 0.1 m, still depth 0.05 m, takes a surge acceleration a = 2 m/s^2 ramped
   in over 1 s (C2 ramp, :class:`warp_isph.motion.UniformAccelerationMotion`)
   and held; nu = 1e-3 m^2/s damps the sloshing. Exact answer once the liquid
   is at rest in the tank: force of the liquid on the tank (tank axes)
   F = M (-a, 0, -g), M the liquid mass per metre, and a plane free surface
   tilted by atan(a/g), rising at the rear wall (x < 0). Target: 2 % on F_x;
   the tilt is reported too (wave probes at x = +-0.03 m, and a line fitted
   through probes every 10 mm).
2. Galilean invariance: a y-z section sloshing from a cosine surface, at rest
   and under constant-velocity sway (analytic source, and a table); loads must
   agree to round-off.

Runs at dx = 5 mm and 2.5 mm (a few minutes on one CPU core; ``--quick``: 5 mm
only). Writes ``validation/results/moving_tank.json`` and ``moving_tank.png``.

    python validation/moving_tank.py [--quick]
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np
import warp as wp

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.figures import save_figure, subplots
from warp_isph.motion import TableMotion, UniformAccelerationMotion, loads_to_earth
from warp_isph.probes import ProbeSet, WaveProbe

from common import RESULTS, start, write_result  # noqa: E402
log = logging.getLogger("validation.moving_tank")

L, H, DEPTH = 0.1, 0.1, 0.05
ACCEL, GRAVITY, NU = 2.0, 9.81, 1.0e-3
RAMP, T_END, AVERAGE_FROM = 1.0, 1.8, 1.3
PROBE_X = 0.03
PROFILE_X = np.linspace(-0.04, 0.04, 9)
FORCE_TARGET = 0.02


def constant_acceleration(dx: float) -> dict:
    model = ModelBuilder(Tank((L, H)), dx, viscosity=NU, gravity=GRAVITY).fill(DEPTH).finalize("cpu")
    solver = SolverISPH(model, SolverConfig())
    s0, s1, ctl = model.state(), model.state(), model.control()
    waves = [WaveProbe("left", (-PROBE_X,)), WaveProbe("right", (PROBE_X,))]
    probes = ProbeSet(solver, waves=waves)
    profile = ProbeSet(solver, waves=[WaveProbe(f"x{k}", (float(x),)) for k, x in enumerate(PROFILE_X)])
    motion = UniformAccelerationMotion(acceleration=(ACCEL, 0.0, 0.0), ramp_time=RAMP)
    m = model.liquid_mass
    t, steps, rows = 0.0, 0, []
    next_probe = 0.0
    wall = time.perf_counter()
    while t < T_END:
        sample = motion.apply(ctl, t)
        dt = solver.stable_dt(s0, ctl)
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
        t += dt
        steps += 1
        ld = solver.loads()
        slope = math.nan
        if t >= next_probe:
            pv = probes.evaluate(s0)
            slope = (pv["right"] - pv["left"]) / (2.0 * PROBE_X)
            next_probe += 0.01
        earth = loads_to_earth(ld.force, ld.moment, sample, model.tank.reference_point)
        rows.append([t, *ld.force, slope, *earth.force])
    wall = time.perf_counter() - wall
    rows = np.array(rows)
    late = rows[rows[:, 0] >= AVERAGE_FROM]
    fx, fz = late[:, 1].mean(), late[:, 3].mean()
    slope = float(np.nanmean(late[:, 4]))
    elev = profile.evaluate(s0)
    eta = np.array([elev[f"x{k}"] for k in range(len(PROFILE_X))])
    fit = np.polyfit(PROFILE_X, eta, 1)
    tilt_exact = math.degrees(math.atan(ACCEL / GRAVITY))
    stats = solver.stats()
    out = {
        "spacing_m": dx,
        "n_fluid": model.n_fluid,
        "steps": steps,
        "wall_time_s": round(wall, 2),
        "liquid_mass_kg_per_m": m,
        "force_x_mean_N_per_m": fx,
        "force_x_exact_N_per_m": -m * ACCEL,
        "force_x_rel_error": fx / (-m * ACCEL) - 1.0,
        "force_x_rel_std": float(late[:, 1].std() / (m * ACCEL)),
        "force_z_rel_error": fz / (-m * GRAVITY) - 1.0,
        "tilt_exact_deg": tilt_exact,
        "tilt_probes_deg": math.degrees(math.atan(-slope)),
        "tilt_probes_rel_error": math.atan(-slope) / math.atan(ACCEL / GRAVITY) - 1.0,
        "tilt_fit_deg": math.degrees(math.atan(-fit[0])),
        "tilt_fit_rel_error": math.atan(-fit[0]) / math.atan(ACCEL / GRAVITY) - 1.0,
        "mean_level_shift_m": float(fit[1]),
        "force_x_within_target": bool(abs(fx / (-m * ACCEL) - 1.0) <= FORCE_TARGET),
        "cg_failures": stats["failures"],
        "cg_iterations_mean": stats["iterations_mean"],
    }
    log.info("dx = %g m: F_x error %+.3f %%, tilt %.3f deg (exact %.3f), %d steps in %.1f s",
             dx, 100 * out["force_x_rel_error"], out["tilt_probes_deg"], tilt_exact, steps, wall)
    return {"summary": out, "series": rows, "profile": (PROFILE_X, eta), "fit": fit, "cloud": s0.to_numpy()}


def step_from_rest(model, motion, t_end: float, probes=None, record_from: float = 0.0, max_steps: int = 100_000):
    """Step ``model`` from rest to ``t_end`` [s] under ``motion`` (None: the tank at rest), default
    solver options, at most ``max_steps`` steps. Returns (rows, positions, the solver's stats):
    per step, t [s], the force [N/m] and moment [N m/m] of the liquid on the tank (tank axes),
    then the elevations [m] of the wave ``probes`` from ``record_from`` [s] on (NaN before);
    the particle positions [m] at the end."""
    solver = SolverISPH(model, SolverConfig())
    s0, s1, ctl = model.state(), model.state(), model.control()
    ps = ProbeSet(solver, waves=probes) if probes else None
    t, rows = 0.0, []
    for _ in range(max_steps):
        if t >= t_end:
            break
        if motion is not None:
            motion.apply(ctl, t)
        dt = solver.stable_dt(s0, ctl)
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
        t += dt
        ld = solver.loads()
        row = [t, *ld.force, *ld.moment]
        if ps is not None:
            vals = ps.evaluate(s0) if t >= record_from else {p.name: math.nan for p in probes}
            row += [vals[p.name] for p in probes]
        rows.append(row)
    return np.array(rows), s0.particle_x.numpy().copy(), solver.stats()


def galilean(dx: float, t_end: float = 0.4) -> dict:
    surface = lambda p: 0.005 * np.cos(math.pi * (p[:, 0] + 0.5 * L) / L)  # noqa: E731

    def run(motion):
        model = ModelBuilder(Tank((L, 0.08), plane="yz"), dx).fill(DEPTH, surface=surface).finalize("cpu")
        rows, x, _ = step_from_rest(model, motion, t_end)
        return rows, x, model.liquid_mass * model.gravity

    rest, x_rest, weight = run(None)
    moving, x_moving, _ = run(UniformAccelerationMotion(velocity=(0.0, 0.5, 0.0)))
    tt = np.linspace(0.0, 1.0, 101)
    table, x_table, _ = run(TableMotion(tt, {"sway": 0.1 + 0.5 * tt}))
    same = rest.shape == moving.shape == table.shape
    out = {
        "spacing_m": dx,
        "steps": len(rest),
        "sway_velocity_m_s": 0.5,
        "loads_identical_analytic": bool(same and np.array_equal(rest, moving)),
        "loads_max_abs_diff_analytic_rel_weight": float(np.abs(rest - moving).max() / weight) if same else None,
        "loads_max_abs_diff_table_rel_weight": float(np.abs(rest - table).max() / weight) if same else None,
        "positions_max_abs_diff_table_m": float(np.abs(x_rest - x_table).max()),
        "max_sloshing_force_y_rel_weight": float(np.abs(rest[:, 2]).max() / weight),
    }
    log.info("Galilean dx = %g m: identical = %s, table diff %.2e of the weight", dx,
             out["loads_identical_analytic"], out["loads_max_abs_diff_table_rel_weight"])
    return out


def figure(results: list[dict], path: Path) -> None:
    fig, ax = subplots(1, 3, figsize=(14, 4.2))
    for r in results:
        s, rows = r["summary"], r["series"]
        m = s["liquid_mass_kg_per_m"]
        lab = f"dx = {1000 * s['spacing_m']:g} mm"
        ax[0].plot(rows[:, 0], rows[:, 1] / (-m * ACCEL), lw=0.8, label=lab)
        ok = np.isfinite(rows[:, 4])
        ax[1].plot(rows[ok, 0], np.degrees(np.arctan(-rows[ok, 4])), lw=0.8, label=lab)
    ramp = np.clip(np.linspace(0, T_END, 400) / RAMP, 0, 1)
    tr = np.linspace(0, T_END, 400)
    ax[0].plot(tr, ramp**3 * (10 - 15 * ramp + 6 * ramp**2), "k--", lw=0.8, label="a(t)/a (quasi-static)")
    ax[0].axhspan(1 - FORCE_TARGET, 1 + FORCE_TARGET, color="0.85", zorder=0, label="+-2 %")
    ax[0].axvline(AVERAGE_FROM, color="0.5", ls=":")
    ax[0].set(xlabel="t [s]", ylabel="F_x / (-M a)  [-]", title="force of the liquid on the tank, tank x")
    ax[1].axhline(math.degrees(math.atan(ACCEL / GRAVITY)), color="k", ls="--", lw=0.8, label="atan(a/g)")
    ax[1].axvline(AVERAGE_FROM, color="0.5", ls=":")
    ax[1].set(xlabel="t [s]", ylabel="tilt [deg]", title="free-surface tilt (probes at x = +-30 mm)")
    fine = results[-1]
    cloud = fine["cloud"]
    n_fluid = fine["summary"]["n_fluid"]
    x = cloud["particle_x"]
    ax[2].scatter(x[:n_fluid, 0], x[:n_fluid, 2], s=2, c=cloud["particle_p"][:n_fluid], cmap="viridis")
    ax[2].scatter(x[n_fluid:, 0], x[n_fluid:, 2], s=2, c="0.6")
    px, eta = fine["profile"]
    ax[2].plot(px, DEPTH + eta, "ro", ms=4, label="wave probes")
    xl = np.linspace(-L / 2, L / 2, 10)
    ax[2].plot(xl, DEPTH - ACCEL / GRAVITY * xl, "k--", lw=1, label="exact plane")
    ax[2].set(xlabel="x [m] (tank frame)", ylabel="z [m]", aspect="equal",
              title=f"t = {T_END} s, dx = {1000 * fine['summary']['spacing_m']:g} mm (colour: p)")
    for a, where in zip(ax, ("lower right", "lower right", "lower left")):
        a.legend(fontsize=7, loc=where)
    fig.suptitle(f"Uniform tank acceleration a = {ACCEL} m/s^2 (surge, ramped over {RAMP} s), "
                 f"nu = {NU} m^2/s; frames: tank axes, z up")
    save_figure(fig, path, dpi=130)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse resolution only (dx = 5 mm)")
    args = start(parser, argv)
    spacings = [0.005] if args.quick else [0.005, 0.0025]
    results = [constant_acceleration(dx) for dx in spacings]
    gal = [galilean(dx) for dx in spacings]
    fine = results[-1]["summary"]
    summary = {
        "case": "moving tank: uniform constant acceleration and Galilean invariance",
        "frames": "tank frame (z up, origin at the centre of the tank floor); force of the liquid on the tank",
        "sign": "F = M (g_tank - a): F_x = -M a for a surge acceleration a > 0",
        "setup": {"L_m": L, "H_m": H, "depth_m": DEPTH, "accel_m_s2": ACCEL, "gravity_m_s2": GRAVITY,
                  "nu_m2_s": NU, "ramp_s": RAMP, "t_end_s": T_END, "average_from_s": AVERAGE_FROM,
                  "warp": wp.config.version},
        "force_target_rel": FORCE_TARGET,
        "constant_acceleration": [r["summary"] for r in results],
        "galilean": gal,
        "passed": bool(fine["force_x_within_target"] and all(g["loads_identical_analytic"] for g in gal)),
    }
    write_result("moving_tank", summary)
    figure(results, RESULTS / "moving_tank.png")
    log.info("wrote %s and %s; passed = %s", RESULTS / "moving_tank.json", RESULTS / "moving_tank.png",
             summary["passed"])
    return 0 if summary["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
