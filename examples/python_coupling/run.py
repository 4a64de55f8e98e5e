"""A ship-roll equation in plain Python coupled to a warp_isph tank through the coupling API.

    python examples/python_coupling/run.py            # 20 s simulated, a few minutes on one CPU core
    python examples/python_coupling/run.py --quick    # 3 s, no files (a smoke test)

The ship and the tank are those of ``examples/antiroll_tank`` (the tank case
``antiroll_tank.toml``, the ship tuned to its first sloshing mode by that
example's ``design()``), but the ship is a Python function and the coupling is
a predictor-corrector over each ship step of ``--step`` seconds:

1. predictor: integrate the roll equation over the step with the tank moment of
   the last step held; ``snapshot`` the tank; ``advance`` it to the predicted
   end motion (roll, roll rate, roll acceleration);
2. corrector: ``restore`` the tank; integrate the roll equation again with the
   predicted step-mean tank moment; ``advance`` the tank to the corrected end
   motion; keep its step-mean moment for the next step.

Writes ``results/python_coupling.json`` (roll amplitudes free and frozen, the
corrector's change of the tank moment, wall times) and
``results/python_coupling_roll.png``.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ANTIROLL = HERE.parent / "antiroll_tank"
sys.path.insert(0, str(ANTIROLL))
from run import amplitude, design, parser, plot, start, write_results  # noqa: E402  (the anti-roll example's)

log = logging.getLogger("python_coupling")


class ShipRoll:
    """(I + I_f) phi'' + B44 phi' + (C44 - k_f) phi = M_wave(t) + L_t K_tank, SI, RK4 sub-steps
    of at most ``substep`` [s] with the tank moment K_tank [N m/m] held over a call."""

    def __init__(self, d: dict, frozen: bool, substep: float = 1e-3):
        self.d, self.frozen, self.substep = d, frozen, substep
        self.inertia = d["inertia"] + (d["frozen_inertia"] if frozen else 0.0)
        self.restoring = d["restoring"] - (d["frozen_heeling"] if frozen else 0.0)

    def wave(self, t: float) -> float:
        u = min(max(t / 3.0, 0.0), 1.0)                      # C2 ramp over 3 s
        return self.d["wave_amplitude"] * u ** 3 * (10 - 15 * u + 6 * u * u) * math.sin(
            2.0 * math.pi * t / self.d["wave_period"])

    def acc(self, t: float, phi: float, dphi: float, k_tank: float) -> float:
        external = self.wave(t) + (0.0 if self.frozen else self.d["tank_length"] * k_tank)
        return (external - self.d["damping"] * dphi - self.restoring * phi) / self.inertia

    def step(self, t: float, h: float, phi: float, dphi: float, k_tank: float) -> tuple[float, float, float]:
        """(phi, phi_dot, phi_ddot) at t + h."""
        n = max(1, math.ceil(h / self.substep - 1e-9))
        dt = h / n
        for _ in range(n):
            a1 = self.acc(t, phi, dphi, k_tank)
            v2 = dphi + dt / 2 * a1
            a2 = self.acc(t + dt / 2, phi + dt / 2 * dphi, v2, k_tank)
            v3 = dphi + dt / 2 * a2
            a3 = self.acc(t + dt / 2, phi + dt / 2 * v2, v3, k_tank)
            v4 = dphi + dt * a3
            a4 = self.acc(t + dt, phi + dt * v3, v4, k_tank)
            phi += dt / 6 * (dphi + 2 * v2 + 2 * v3 + v4)
            dphi += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            t += dt
        return phi, dphi, self.acc(t, phi, dphi, k_tank)


def run_frozen(d: dict, t_end: float, h: float) -> dict:
    ship = ShipRoll(d, frozen=True)
    phi = dphi = 0.0
    t_out, roll = [0.0], [0.0]
    for k in range(int(round(t_end / h))):
        phi, dphi, _ = ship.step(k * h, h, phi, dphi, 0.0)
        t_out.append((k + 1) * h)
        roll.append(phi)
    return {"time": np.array(t_out), "roll": np.array(roll)}


def run_coupled(d: dict, t_end: float, h: float) -> dict:
    from warp_isph.coupling import CoupledTank

    ship = ShipRoll(d, frozen=False)
    tank = CoupledTank(ANTIROLL / "antiroll_tank.toml")     # pivot = reference point = the roll axis
    motion = lambda p, v, a: ([0, 0, 0, p, 0, 0], [0, 0, 0, v, 0, 0], [0, 0, 0, a, 0, 0])  # noqa: E731
    phi = dphi = 0.0
    k_tank = tank.loads().moment[0]             # the liquid at rest
    snap = None
    rows, corrections = [(0.0, 0.0, k_tank, 0.0)], []
    wall0 = time.perf_counter()
    for k in range(int(round(t_end / h))):
        t = k * h
        snap = tank.snapshot(snap)
        predicted = ship.step(t, h, phi, dphi, k_tank)                 # predictor: last moment held
        k_pred = tank.advance(h, *motion(*predicted)).mean.moment[0]
        tank.restore(snap)
        phi, dphi, ddphi = ship.step(t, h, phi, dphi, k_pred)          # corrector: the step's mean moment
        k_tank = tank.advance(h, *motion(phi, dphi, ddphi)).mean.moment[0]
        corrections.append(abs(k_tank - k_pred))
        rows.append((t + h, phi, k_tank, ship.wave(t + h)))
    wall = time.perf_counter() - wall0
    r = np.array(rows)
    return {"time": r[:, 0], "roll": r[:, 1], "tank_K": r[:, 2], "wave_moment": r[:, 3], "wall_s": wall,
            "steps": len(rows) - 1, "sph_steps": tank.sim.steps, "corrections": np.array(corrections)}


def main(argv=None) -> int:
    p = parser(__doc__, HERE / "results", "no files (smoke test)")
    p.add_argument("--step", type=float, default=0.02, help="ship step [s] (default 0.02)")
    args, t_end = start(p, argv)
    h = args.step
    d = design()
    frozen = run_frozen(d, t_end, h)
    free = run_coupled(d, t_end, h)
    T = d["wave_period"]
    a_free, a_frozen = amplitude(free["time"], free["roll"], T), amplitude(frozen["time"], frozen["roll"], T)
    k_amp = 0.5 * float(np.ptp(free["tank_K"][free["time"] >= t_end - 4 * T]))
    result = {
        "t_end_s": t_end, "ship_step_s": h, "wave_period_s": T,
        "roll_amplitude_free_deg": math.degrees(a_free), "roll_amplitude_frozen_deg": math.degrees(a_frozen),
        "amplitude_ratio_free_over_frozen": a_free / a_frozen if a_frozen > 0 else math.nan,
        "amplitude_window": "half peak-to-peak over the last 4 wave periods",
        "tank_moment_amplitude_Nm": k_amp * d["tank_length"],
        "corrector_change_rms_over_moment_amplitude": float(np.sqrt(np.mean(free["corrections"] ** 2)) / k_amp)
        if k_amp > 0 else math.nan,
        "wall_time_coupled_s": free["wall_s"], "sph_steps": free["sph_steps"], "ship_steps": free["steps"],
        "wall_ms_per_ship_step": 1e3 * free["wall_s"] / free["steps"],
    }
    log.info("roll amplitude at resonance: free %.3f deg, frozen %.3f deg (ratio %.3f); corrector changed the "
             "tank moment by %.2g of its amplitude (rms); %.1f s wall, %d SPH steps", result["roll_amplitude_free_deg"],
             result["roll_amplitude_frozen_deg"], result["amplitude_ratio_free_over_frozen"],
             result["corrector_change_rms_over_moment_amplitude"], free["wall_s"], free["sph_steps"])
    if not args.quick:
        write_results(args.results, "python_coupling", result, lambda path: plot(
            free, frozen, d, path, free_label="liquid free (warp_isph CoupledTank)",
            roll_label="roll [deg] (z up, port up +)", how=f"Python predictor-corrector, ship step {h * 1e3:.0f} ms",
            resonance="the roll resonance"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
