"""Coupling API benchmark: the cost of a ship step, of its parts, and of several tanks in one process.

For the seed tank rolled in its y-z plane (0.1 m x 0.065 m, depth 0.05 m,
``--spacing``) and ship steps of ``--step`` seconds, medians over ``--repeat``
interleaved runs of ``--ship-steps`` steps:

* ``advance``: :meth:`warp_isph.coupling.CoupledTank.advance` per ship step,
  and beside it the same sub-steps done by hand (``Control.set_pivot_motion``,
  ``SolverISPH.step``, ``solver.loads()``): the API's overhead;
* ``snapshot + restore``: one of each (predictor-corrector adds them and a
  second advance per ship step);
* ``set_pivot_motion``, ``loads()``: one call each (2000 calls);
* two tanks stepped in turn against one: wall per ship step of the pair, and
  the device memory each tank holds (its Warp arrays).

Usage: ``python benchmarks/coupling_bench.py [--spacing 0.004] [--step 0.02] [--ship-steps 20]
[--repeat 3]``. Prints a table and writes ``benchmarks/results/coupling.json``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from common import RESULTS, commit, processor, quiet_warp, write_json  # benchmarks/common.py, beside this script


def _motion(t: float):
    w, a = 2.0 * math.pi / 0.4, 0.02
    return [0, 0, 0, a * math.sin(w * t), 0, 0], [0, 0, 0, a * w * math.cos(w * t), 0, 0], \
        [0, 0, 0, -a * w * w * math.sin(w * t), 0, 0]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=0.004)
    p.add_argument("--step", type=float, default=0.02)
    p.add_argument("--ship-steps", type=int, default=20)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--json", type=Path, default=RESULTS / "coupling.json")
    args = p.parse_args(argv)
    quiet_warp()
    from warp_isph import ModelBuilder, Tank
    from warp_isph.coupling import CoupledTank
    from warp_isph.kinematics import quintic_hermite
    from warp_isph.memory import held_bytes

    build = lambda: ModelBuilder(Tank(size=(0.1, 0.065), plane="yz"), args.spacing).fill(0.05).finalize("cpu")  # noqa: E731
    h, n = args.step, args.ship_steps
    times: dict[str, list[float]] = {k: [] for k in ("advance", "by_hand", "pair", "snapshot_restore",
                                                    "set_pivot_motion", "loads")}
    substeps = []
    for _ in range(args.repeat):
        tank = CoupledTank(build())
        tank.set_motion(*_motion(0.0))
        tank.advance(h, *_motion(h))                 # compile and warm up
        w0 = time.perf_counter()
        for k in range(n):
            out = tank.advance(h, *_motion((k + 2) * h))
            substeps.append(out.substeps)
        times["advance"].append((time.perf_counter() - w0) / n)

        sim = tank.sim
        solver, s0, s1, ctl = sim.solver, sim.state, sim._scratch, sim.control
        w0 = time.perf_counter()
        for k in range(n):
            t, t_end, t0 = sim.time, sim.time + h, sim.time
            start, end = _motion(t), _motion(t_end)
            while t < t_end - 1e-12:
                dt = solver.stable_dt(s0, ctl)
                dt = (t_end - t) / max(1, math.ceil((t_end - t) / dt - 1e-9))
                ctl.set_pivot_motion(*quintic_hermite(start, end, h, t + 0.5 * dt - t0), pivot=tank.pivot)
                solver.step(s0, s1, ctl, dt)
                s0, s1 = s1, s0
                t += dt
                solver.loads()
            sim.time = t
        times["by_hand"].append((time.perf_counter() - w0) / n)

        snap = tank.snapshot()
        w0 = time.perf_counter()
        for _ in range(200):
            snap = tank.snapshot(snap)
            tank.restore(snap)
        times["snapshot_restore"].append((time.perf_counter() - w0) / 200)
        w0 = time.perf_counter()
        for _ in range(2000):
            ctl.set_pivot_motion(*_motion(0.1), pivot=tank.pivot)
        times["set_pivot_motion"].append((time.perf_counter() - w0) / 2000)
        w0 = time.perf_counter()
        for _ in range(2000):
            solver.loads()
        times["loads"].append((time.perf_counter() - w0) / 2000)

        a, b = CoupledTank(build()), CoupledTank(build())
        for tk in (a, b):
            tk.set_motion(*_motion(0.0))
            tk.advance(h, *_motion(h))
        w0 = time.perf_counter()
        for k in range(n):
            a.advance(h, *_motion((k + 2) * h))
            b.advance(h, *_motion((k + 2) * h))
        times["pair"].append((time.perf_counter() - w0) / n)
    mem = held_bytes(tank.sim)
    med = {k: statistics.median(v) for k, v in times.items()}
    result = {
        "commit": commit(), "machine": processor(), "device": "cpu",
        "spacing_m": args.spacing, "fluid_particles": tank.model.n_fluid, "particles": tank.model.n,
        "ship_step_s": h, "ship_steps": n, "repeat": args.repeat, "substeps_per_ship_step": float(np.mean(substeps)),
        "ms_per_ship_step": {"advance": 1e3 * med["advance"], "same_substeps_by_hand": 1e3 * med["by_hand"],
                             "two_tanks_in_turn": 1e3 * med["pair"]},
        "us_per_call": {"snapshot_plus_restore": 1e6 * med["snapshot_restore"],
                        "set_pivot_motion": 1e6 * med["set_pivot_motion"], "loads": 1e6 * med["loads"]},
        "device_bytes_per_tank": mem,
    }
    print(f"seed tank rolled, {tank.model.n_fluid} fluid / {tank.model.n} particles, ship step {h} s "
          f"({result['substeps_per_ship_step']:.1f} SPH steps), medians of {args.repeat}")
    for k, v in result["ms_per_ship_step"].items():
        print(f"  {k:28s} {v:8.2f} ms per ship step")
    for k, v in result["us_per_call"].items():
        print(f"  {k:28s} {v:8.1f} us per call")
    print(f"  {'device memory per tank':28s} {mem / 1e6:8.2f} MB")
    write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
