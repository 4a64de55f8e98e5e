"""Reduced-order tank cost per step: the Python object and its FMU under fmpy.

The ROM of linear theory for the seed tank rolled in its y-z plane (3 modes) stepped
``--steps`` times at ``--step`` seconds: :class:`warp_isph.rom.TankROM` (``set_inputs`` of 3
inputs, ``do_step``, ``get_outputs``) and the FMU of :func:`warp_isph.adapters.rom_fmu.build_rom_fmu`
under fmpy's ``FMU2Slave`` (``setReal`` of 3 inputs, ``doStep``, ``getReal`` of all 9 outputs), with
the worker-process binary (the default) and with pythonfmu's in-process one.

Usage: ``python benchmarks/rom_bench.py [--steps 5000] [--step 0.01] [--repeats 5]`` (the runs
interleaved, the best and the median reported); writes ``benchmarks/results/rom.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

from common import RESULTS, commit, write_json  # benchmarks/common.py, beside this script


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--step", type=float, default=0.01)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", type=Path, default=RESULTS / "rom.json")
    args = p.parse_args(argv)
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from warp_isph.adapters.rom_fmu import build_rom_fmu
    from warp_isph.rom import ROM_FORMAT, RomSpec, TankROM, linear_modes, rigid_part

    L, h, m_l = 0.1, 0.05, 5.0
    modes = linear_modes(L, h, m_l, 9.81, 3)
    m0, h0 = rigid_part(m_l, h, modes)
    spec = RomSpec("sway", 1, m_l, h, (0.0, 0.0, 0.0), 9.81, m0, h0, modes, 2, "yz")
    n, dt = args.steps, args.step
    w = 2.0 * math.pi / 0.4
    rom = TankROM(spec)

    def inputs(t):
        return [0.02 * math.sin(w * t), 0.02 * w * math.cos(w * t), -0.02 * w * w * math.sin(w * t)]

    def python_run() -> float:
        rom.setup(0.0)
        t0 = time.perf_counter()
        for k in range(n):
            rom.set_inputs(dict(zip(("roll", "roll_vel", "roll_acc"), inputs(k * dt))))
            rom.do_step(k * dt, dt)
            rom.get_outputs()
        return 1e6 * (time.perf_counter() - t0) / n

    slaves = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rom.json"
        path.write_text(json.dumps({"format": ROM_FORMAT, "case": "seed tank, linear theory", **spec.__dict__}))
        for binary in ("worker", "pythonfmu"):
            os.environ["WARP_ISPH_FMU_BINARY"] = binary
            fmu = build_rom_fmu(path, Path(tmp) / f"tank_rom_{binary}.fmu")
            md = read_model_description(str(fmu))
            vr = {v.name: v.valueReference for v in md.modelVariables}
            slaves[binary] = (md, extract(str(fmu)), vr)
        os.environ.pop("WARP_ISPH_FMU_BINARY", None)

        def fmu_run(binary) -> float:
            md, unzipped, vr = slaves[binary]
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName="rom")
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            ins = [vr["roll"], vr["roll_vel"], vr["roll_acc"]]
            outs = [vr[n_] for n_ in ("fx", "fy", "fz", "mx", "my", "mz", "cog_x", "cog_y", "cog_z")]
            t0 = time.perf_counter()
            for k in range(n):
                slave.setReal(ins, inputs(k * dt))
                slave.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
                slave.getReal(outs)
            us = 1e6 * (time.perf_counter() - t0) / n
            slave.terminate()
            slave.freeInstance()
            return us

        runs = {"python_TankROM": [], "fmu_under_fmpy_worker_binary": [], "fmu_under_fmpy_pythonfmu_binary": []}
        for _ in range(args.repeats):            # interleaved: the machine's speed drifts between runs
            runs["python_TankROM"].append(python_run())
            runs["fmu_under_fmpy_worker_binary"].append(fmu_run("worker"))
            runs["fmu_under_fmpy_pythonfmu_binary"].append(fmu_run("pythonfmu"))
    best = {k: min(v) for k, v in runs.items()}
    median = {k: float(sorted(v)[len(v) // 2]) for k, v in runs.items()}
    result = {"commit": commit(), "steps": n, "step_s": dt, "modes": 3, "repeats": args.repeats,
              "us_per_step": best, "us_per_step_median": median, "us_per_step_runs": runs,
              "note": "per step: setReal of 3 inputs, doStep, getReal of 9 outputs; the worker binary makes "
                      "each step one pipe round trip to the model's process (polled for up to "
                      "WARP_ISPH_FMU_SPIN_US, 200 us); us_per_step: the best of the repeats, as timeit reports"}
    for k in runs:
        each = ", ".join(f"{x:.1f}" for x in runs[k])
        print(f"{k}: best {best[k]:.1f} us per step, median {median[k]:.1f} (runs {each})")
    write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
