"""A ship with two anti-roll tanks in one FMU, coupled to a ship-roll FMU with libcosimpy.

    python examples/ship_tanks/run.py            # 20 s simulated, a few minutes on one CPU core
    python examples/ship_tanks/run.py --quick    # 3 s, no files (a smoke test)

The tank of ``examples/antiroll_tank`` split in two sections, 1 m fore and 1 m aft of the roll
axis's reference point (``ship.toml``), in one ship FMU (``warp-isph fmu ship.toml``), driven by
that example's ship-roll FMU (the same design, tank_length 0.25 m per section) in
``OspSystemStructure.xml``. In pure roll the two sections see the same motion, so the ship should
roll as with antiroll_tank's single tank; the yaw and pitch moments of the two cancel.

Writes ``results/ship_tanks.json`` and ``results/ship_tanks_roll.png``.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from warp_isph.figures import save_figure, subplots

HERE = Path(__file__).resolve().parent
ANTIROLL = HERE.parent / "antiroll_tank"
sys.path.insert(0, str(ANTIROLL))
from run import SHIP_GROUPS, SHIP_SCRIPT, SHIP_UNIT_DEFINITIONS, SHIP_UNITS, amplitude, design, parser, start  # noqa: E402

log = logging.getLogger("ship_tanks")


def build(build_dir: Path) -> None:
    from warp_isph.adapters.fmi import build_script_fmu
    from warp_isph.adapters.ship_fmu import build_ship_fmu

    build_dir.mkdir(parents=True, exist_ok=True)
    build_ship_fmu(HERE / "ship.toml", build_dir / "ship.fmu")
    build_script_fmu(SHIP_SCRIPT, build_dir / "ShipRoll.fmu", SHIP_UNITS, osp=SHIP_GROUPS,
                     unit_definitions=SHIP_UNIT_DEFINITIONS,
                     description="1-DOF ship roll with an anti-roll tank moment input (warp_isph example)")


def run(t_end: float, step: float = 0.01) -> dict:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_osp_config_file(str(HERE / "OspSystemStructure.xml"))
    ids = {info.name.decode(): info.index for info in ex.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in ids.items()}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ship_vars = [refs["ship"][v] for v in ("roll", "wave_moment")]
    tank_vars = [refs["tanks"][v] for v in ("mx", "my", "mz", "fore_mx", "aft_mx")]
    rows = []
    wall0 = time.perf_counter()
    for k in range(int(round(t_end / step))):
        if not ex.step(1):
            raise RuntimeError(f"the co-simulation failed at t = {k * step:.3f} s (see the log above)")
        rows.append([(k + 1) * step, *obs.last_real_values(ids["ship"], ship_vars),
                     *obs.last_real_values(ids["tanks"], tank_vars)])
    a = np.array(rows)
    names = ("time", "roll", "wave_moment", "mx", "my", "mz", "fore_mx", "aft_mx")
    return {**{n: a[:, k] for k, n in enumerate(names)}, "wall_s": time.perf_counter() - wall0, "steps": len(rows)}


def plot(res: dict, single: float | None, path: Path) -> None:
    fig, (ax1, ax2) = subplots(2, 1, figsize=(9, 6), sharex=True)
    ax1.plot(res["time"], np.degrees(res["roll"]), "C0-", lw=1.2, label="two tank sections (ship FMU)")
    if single is not None:
        ax1.axhline(single, color="0.5", ls="--", lw=0.8, label=f"antiroll_tank, one tank: {single:.3f} deg")
        ax1.axhline(-single, color="0.5", ls="--", lw=0.8)
    ax1.set_ylabel("roll [deg] (SNAME)")
    ax1.legend(loc="upper right")
    ax1.grid(alpha=0.3)
    ax2.plot(res["time"], 0.25 * res["fore_mx"], "C1-", lw=1.0, label="fore section roll moment")
    ax2.plot(res["time"], 0.25 * res["aft_mx"], "C2--", lw=1.0, label="aft section roll moment")
    ax2.plot(res["time"], 0.25 * res["mz"], "C3-", lw=0.8, label="total yaw moment")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("moment [N m]")
    ax2.legend(loc="upper right")
    ax2.grid(alpha=0.3)
    save_figure(fig, path)


def main(argv=None) -> int:
    args, t_end = start(parser(__doc__, HERE / "results", "no files"), argv)
    d = design()
    build(HERE / "build")
    res = run(t_end)
    T = d["wave_period"]
    roll = amplitude(res["time"], res["roll"], T)
    last = res["time"] >= t_end - 4 * T
    single_path = ANTIROLL / "results" / "antiroll.json"
    single = json.loads(single_path.read_text())["roll_amplitude_free_deg"] if single_path.is_file() else None
    result = {"t_end_s": t_end, "step_s": 0.01, "wave_period_s": T, "roll_amplitude_deg": math.degrees(roll),
              "antiroll_tank_single_tank_roll_deg": single,
              "fore_aft_roll_moment_max_difference_Nm": 0.25 * float(np.max(np.abs(res["fore_mx"] - res["aft_mx"]))),
              "section_roll_moment_amplitude_Nm": 0.125 * float(np.ptp(res["fore_mx"][last])),
              "yaw_moment_max_abs_Nm": 0.25 * float(np.max(np.abs(res["mz"]))),
              "wall_time_s": res["wall_s"], "steps": res["steps"]}
    log.info("roll amplitude %.3f deg (one tank in antiroll_tank: %s deg); fore/aft roll moments differ by at most "
             "%.2g N m; yaw moment at most %.2g N m; %.0f s wall", result["roll_amplitude_deg"], single,
             result["fore_aft_roll_moment_max_difference_Nm"], result["yaw_moment_max_abs_Nm"], res["wall_s"])
    if not args.quick:
        args.results.mkdir(parents=True, exist_ok=True)
        (args.results / "ship_tanks.json").write_text(json.dumps(result, indent=2))
        plot(res, single, args.results / "ship_tanks_roll.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
