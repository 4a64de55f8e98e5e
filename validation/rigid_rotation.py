"""Rigid rotation of a completely filled, closed tank.

A 2D x-z tank, L = H = 0.1 m, filled to the roof, turns about the y axis
through its centre at a constant rate Omega from t = 0, the liquid already
turning with it (at rest in the tank frame). Rigid rotation is an exact
solution of the Navier-Stokes equations, so the liquid stays at rest in the
tank frame and the pressure is, in tank axes,

    p(r, t) = rho [ g_t(t) . r + Omega^2 |r - c|^2 / 2 ] + C(t),

g_t(t) = R(t)^T g the gravity vector in tank axes (it turns once per
revolution), c the centre of rotation and C(t) a free constant: a closed,
full tank's pressure level is set by nothing in the equations (the solver
pins it; the comparison removes the mean difference). The check exercises
every frame term at once: rotating gravity, the origin's centripetal
acceleration (the tank-frame origin is on the floor, off the axis),
centrifugal, and Coriolis (zero for the exact solution, but any spurious
velocity feels it). Reported: the RMS of p - p_exact (constant removed) over
the fluid particles relative to the exact field's RMS variation, averaged
over the second half of the run (target 2 %), and the spurious velocity RMS
against the rim speed Omega L/2. The same tank at rest is run alongside: its
spurious velocity is the solver's still-water noise at that spacing (~3 cm/s
at 5 and 2.5 mm, lattice and wall noise that no rotation causes), and the
velocity check is that the rotation adds nothing to it (RMS within 1.25x).

    python validation/rigid_rotation.py [--quick]

Writes validation/results/rigid_rotation.json and rigid_rotation.png.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.figures import save_figure, subplots
from warp_isph.motion import TableMotion

from common import RESULTS, start, write_result  # noqa: E402
log = logging.getLogger("validation.rigid_rotation")

L = H = 0.1
RHO, GRAVITY, NU = 1000.0, 9.81, 1.0e-6
OMEGA = 6.0          # rad/s: centrifugal head Omega^2 (L/2)^2 / 2 = 0.045 g H
T_END = 1.0          # s: about one revolution (2 pi / Omega = 1.05 s)
CENTRE = np.array([0.0, 0.0, 0.5 * H])  # tank frame (origin at the floor centre)
TARGET_P = 0.02      # RMS pressure error against the exact field's RMS variation
TARGET_V = 1.25      # spurious speed RMS, rotating / at rest (the solver's still-water noise)


def exact_pressure(x: np.ndarray, g_tank: np.ndarray, omega: float = OMEGA) -> np.ndarray:
    d = x - CENTRE
    r2 = d[:, 0] ** 2 + d[:, 2] ** 2
    return RHO * (x @ g_tank + 0.5 * omega**2 * r2)


def run(dx: float, t_end: float = T_END, omega: float = OMEGA, **options) -> dict:
    model = ModelBuilder(Tank((L, H)), dx, viscosity=NU, gravity=GRAVITY).fill(H).finalize("cpu")
    solver = SolverISPH(model, SolverConfig(**options))
    s0, s1, ctl = model.state(), model.state(), model.control()
    tt = np.linspace(0.0, t_end + 0.5, 301)
    motion = TableMotion(tt, {"pitch": omega * tt, "pitch_vel": np.full_like(tt, omega),
                              "pitch_acc": np.zeros_like(tt)}, pivot=tuple(CENTRE))
    nf = model.n_fluid
    rim = OMEGA * 0.5 * L  # the rotating run's rim speed, also the scale of the run at rest
    t, steps, rows = 0.0, 0, []
    wall = time.perf_counter()
    while t < t_end:
        motion.apply(ctl, t)
        dt = solver.stable_dt(s0, ctl)
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
        t += dt
        steps += 1
        if steps % 5 == 0 or t >= t_end:
            sample = motion.sample(t)
            g_tank = sample.rotation.T @ np.array([0.0, 0.0, -GRAVITY])
            x = s0.particle_x.numpy()[:nf].astype(np.float64)
            p = s0.particle_p.numpy()[:nf].astype(np.float64)
            v = s0.particle_v.numpy()[:nf].astype(np.float64)
            pe = exact_pressure(x, g_tank, omega)
            diff = p - pe
            diff -= diff.mean()
            var = pe - pe.mean()
            rows.append([t, float(np.sqrt(np.mean(diff**2)) / np.sqrt(np.mean(var**2))),
                         float(np.sqrt(np.mean(np.sum(v**2, axis=1))) / rim),
                         float(np.max(np.linalg.norm(v, axis=1)) / rim)])
    wall = time.perf_counter() - wall
    rows = np.array(rows)
    late = rows[rows[:, 0] >= 0.5 * t_end]
    stats = solver.stats()
    out = {
        "spacing_m": dx, "n_fluid": nf, "steps": steps, "wall_time_s": round(wall, 2),
        "omega_rad_s": omega, "t_end_s": t_end, "rim_speed_m_s": rim,
        "pressure_rms_error_rel": float(late[:, 1].mean()),
        "pressure_rms_error_rel_max": float(late[:, 1].max()),
        "velocity_rms_rel_rim": float(late[:, 2].mean()),
        "velocity_max_rel_rim": float(late[:, 3].max()),
        "velocity_rms_m_s": float(late[:, 2].mean() * rim),
        "pressure_pass": bool(late[:, 1].mean() <= TARGET_P),
        "cg_failures": stats["failures"], "wall_crossings": stats.get("wall_crossings"),
    }
    log.info("dx = %g m, Omega = %g rad/s: p error %.2f %% of the field's RMS, spurious |v| RMS %.2f %% of "
             "Omega L/2 (max %.1f %%), %d steps in %.1f s", dx, omega, 100 * out["pressure_rms_error_rel"], 100 * out["velocity_rms_rel_rim"],
             100 * out["velocity_max_rel_rim"], steps, wall)
    # x, p, pe: the last sample, taken at t >= t_end
    return {"summary": out, "series": rows, "x": x, "p": p, "p_exact": pe}


def compare(dx: float) -> dict:
    """The rotating tank and the same tank at rest (the still-water noise floor)."""
    rot, rest = run(dx), run(dx, omega=0.0)
    s = dict(rot["summary"])
    s["at_rest"] = {k: rest["summary"][k] for k in ("pressure_rms_error_rel", "velocity_rms_m_s",
                                                    "velocity_max_rel_rim", "steps")}
    s["velocity_rms_ratio_to_rest"] = s["velocity_rms_m_s"] / rest["summary"]["velocity_rms_m_s"]
    s["velocity_pass"] = bool(s["velocity_rms_ratio_to_rest"] <= TARGET_V)
    log.info("dx = %g m: spurious velocity %.1f mm/s rotating, %.1f mm/s at rest (ratio %.2f)", dx,
             1000 * s["velocity_rms_m_s"], 1000 * rest["summary"]["velocity_rms_m_s"],
             s["velocity_rms_ratio_to_rest"])
    rot["summary"] = s
    return rot


def figure(results: list[dict], path: Path) -> None:
    fig, ax = subplots(1, 3, figsize=(14, 4.2))
    for r in results:
        s, rows = r["summary"], r["series"]
        lab = f"dx = {1000 * s['spacing_m']:g} mm"
        ax[0].plot(rows[:, 0], 100 * rows[:, 1], lw=0.8, label=lab)
        ax[1].plot(rows[:, 0], 100 * rows[:, 2], lw=0.8, label=lab)
    ax[0].axhline(100 * TARGET_P, color="k", ls="--", lw=0.8, label="target")
    ax[0].set(xlabel="t [s]", ylabel="RMS(p - p_exact) / RMS(p_exact) [%]", title="pressure error (constant removed)")
    ax[1].set(xlabel="t [s]", ylabel="RMS |v| / (Omega L/2) [%]", title="spurious velocity in the tank frame")
    fine = results[-1]
    d = fine["p"] - fine["p_exact"]
    d -= d.mean()
    sc = ax[2].scatter(fine["x"][:, 0], fine["x"][:, 2], s=3, c=d, cmap="coolwarm")
    fig.colorbar(sc, ax=ax[2], label="p - p_exact [Pa]")
    ax[2].set(xlabel="x [m] (tank frame)", ylabel="z [m]", aspect="equal",
              title=f"t = {fine['summary']['t_end_s']} s, dx = {1000 * fine['summary']['spacing_m']:g} mm")
    for a in ax[:2]:
        a.legend(fontsize=7)
    fig.suptitle(f"Full closed tank in rigid rotation, Omega = {OMEGA} rad/s about the tank centre (y axis); "
                 "tank axes, z up")
    save_figure(fig, path, dpi=130)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse resolution only (dx = 5 mm)")
    parser.add_argument("--spacings", default=None, help="comma-separated spacings [m] (default 0.005,0.0025)")
    args = start(parser, argv)
    spacings = [0.005] if args.quick else [float(s) for s in (args.spacings or "0.005,0.0025").split(",")]
    results = [compare(dx) for dx in spacings]
    summ = [r["summary"] for r in results]
    out = {"case": "rigid rotation of a full closed tank", "frames": "tank frame, z up; rotation +Omega about +y",
           "exact": "p = rho (g_tank . r + Omega^2 |r - c|^2 / 2) + C(t)", 
           "targets": {"pressure_rms_rel": TARGET_P, "velocity_rms_ratio_to_rest": TARGET_V},
           "runs": summ, "passed": all(s["pressure_pass"] and s["velocity_pass"] for s in summ)}
    name = "rigid_rotation" if not args.quick else "rigid_rotation_quick"
    write_result(name, out)
    figure(results, RESULTS / f"{name}.png")
    log.info("wrote %s; passed = %s", RESULTS / f"{name}.json", out["passed"])
    return 0 if out["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
