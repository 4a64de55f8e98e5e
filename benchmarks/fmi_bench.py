"""FMI co-simulation benchmark: wall time per communication step, and the cost of the FMU layer.

For communication steps of 1 ms and 10 ms it runs the same steps (same case,
same constant inputs, so the same solver sub-steps) four ways and times each
communication step:

* ``core``: :class:`warp_isph.runner.Simulation` alone -- ``advance(t + h)``
  and ``solver.loads()`` (the solver's own cost and the least a coupling needs);
* ``python``: :class:`warp_isph.adapters.fmi.TankCoSimulation` --
  ``set_inputs`` (all 18), ``do_step``, ``get_outputs`` (guards, probes,
  frames conversion included);
* ``fmpy``: the FMU from :func:`~warp_isph.adapters.fmi.build_fmu` under
  fmpy's ``FMU2Slave`` -- ``fmi2SetReal`` (18 inputs), ``fmi2DoStep``,
  ``fmi2GetReal`` (all outputs);
* ``libcosim``: the same FMU in a libcosimpy execution, ``step(1)`` plus a
  last-value observer read of every output (inputs held by an override
  manipulator).

Each variant runs ``--repeat`` times, interleaved; the table gives the
median over the repeats of the mean ms per communication step (and the median
single step), the solver sub-steps per communication step, and the overheads
``python - core`` (the adapter) and ``fmpy - python`` / ``libcosim - python``
(the FMU layer: pythonfmu's C++/Python marshalling and the host). The FMU
layer is also timed alone, free of solver noise: ``fmi2SetReal`` of the 18
inputs and ``fmi2GetReal`` of all outputs, averaged over 2000 calls.

Usage: ``python benchmarks/fmi_bench.py [--case cosine-sloshing] [--set k=v] [--sim-time 0.1]
[--device cpu] [--quick]``. Prints a table and writes ``benchmarks/results/fmi.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
# held inputs: a small translation and rotation in the tank's plane (3D: all six dof)
TRANSLATION = {"pose": 0.002, "vel": 0.01, "acc": 0.3}
ROTATION = {"pose": 0.01, "vel": 0.02, "acc": 0.05}
_INPUTS: dict[str, float] = {}


def _all_inputs():
    return dict(_INPUTS)


def _set_inputs_for(case) -> None:
    from warp_isph.adapters.fmi import DOFS, INPUT_NAMES

    size = case.data["tank"]["size"]
    plane = case.data["tank"]["plane"] if len(size) == 2 else "xyz"
    moving = {"xz": ("surge", "heave", "pitch"), "yz": ("sway", "heave", "roll")}.get(plane, DOFS)
    _INPUTS.clear()
    _INPUTS.update({n: 0.0 for n in INPUT_NAMES})
    for dof in moving:
        if dof == "heave":
            continue
        amp = ROTATION if dof in ("roll", "pitch", "yaw") else TRANSLATION
        _INPUTS[dof], _INPUTS[f"{dof}_vel"], _INPUTS[f"{dof}_acc"] = amp["pose"], amp["vel"], amp["acc"]


def _case(args):
    from warp_isph.adapters.fmi import prepare_case

    return prepare_case(args.case, args.overrides)


def bench_core(args, h: float, n: int) -> dict:
    """Simulation.advance + loads, no adapter (motion applied the adapter's way)."""
    import numpy as np

    from warp_isph.motion import StreamedMotion
    from warp_isph.runner import Simulation

    case = _case(args)
    sim = Simulation(case, args.device)
    motion = StreamedMotion(pivot=case.data["tank"]["reference_point"])
    sim.motion = motion
    u = np.array(list(_all_inputs().values())).reshape(3, 6)
    times, steps0 = [], 0
    for k in range(n + args.warmup):
        t0 = time.perf_counter()
        motion.set(u[0], u[1], u[2])
        motion.apply(sim.control, sim.time)
        sim.advance((k + 1) * h)
        sim.solver.loads()
        if k >= args.warmup:
            times.append(time.perf_counter() - t0)
        else:
            steps0 = sim.steps
    return _summary(times, (sim.steps - steps0) / n)


def bench_python(args, h: float, n: int) -> dict:
    from warp_isph.adapters.fmi import TankCoSimulation

    cs = TankCoSimulation(_case(args), device=args.device)
    cs.setup(0.0)
    inputs = _all_inputs()
    times, steps0 = [], 0
    for k in range(n + args.warmup):
        t0 = time.perf_counter()
        cs.set_inputs(inputs)
        cs.do_step(k * h, h)
        cs.get_outputs()
        if k >= args.warmup:
            times.append(time.perf_counter() - t0)
        else:
            steps0 = cs.sim.steps
    return _summary(times, (cs.sim.steps - steps0) / n)


def bench_fmpy(args, fmu: Path, h: float, n: int, tmp: Path) -> dict:
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = tmp / f"fmpy_{h}"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="tank")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setString([vr["device"]], [args.device])
    s.exitInitializationMode()
    inputs = _all_inputs()
    in_vr, in_val = [vr[k] for k in inputs], list(inputs.values())
    out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    times = []
    for k in range(n + args.warmup):
        t0 = time.perf_counter()
        s.setReal(in_vr, in_val)
        s.doStep(k * h, h)
        s.getReal(out_vr)
        if k >= args.warmup:
            times.append(time.perf_counter() - t0)
    s.terminate()
    s.freeInstance()
    return _summary(times, None)


def bench_marshalling(fmu: Path, tmp: Path, calls: int = 2000) -> dict:
    """The FMU layer alone: fmi2SetReal of the 18 inputs and fmi2GetReal of all outputs through
    pythonfmu, without stepping (mean over ``calls``)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    unzip = tmp / "marshal"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="marshal")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    inputs = _all_inputs()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    in_vr, in_val = [vr[k] for k in inputs], list(inputs.values())
    out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    t0 = time.perf_counter()
    for _ in range(calls):
        s.setReal(in_vr, in_val)
    t1 = time.perf_counter()
    for _ in range(calls):
        s.getReal(out_vr)
    t2 = time.perf_counter()
    s.terminate()
    s.freeInstance()
    return {"set_18_inputs_ms": 1e3 * (t1 - t0) / calls, "get_outputs_ms": 1e3 * (t2 - t1) / calls,
            "outputs": len(out_vr), "calls": calls}


def bench_libcosim(args, fmu: Path, h: float, n: int) -> dict:
    from libcosimpy.CosimEnums import CosimVariableCausality
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(int(round(h * 1e9)))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="tank"))
    variables = list(ex.slave_variables(idx))
    refs = {v.name.decode(): v.reference for v in variables}
    ex.string_initial_value(idx, refs["device"], args.device)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    inputs = _all_inputs()
    out_refs = [v.reference for v in variables if v.causality == CosimVariableCausality.OUTPUT.value]
    times = []
    for k in range(n + args.warmup):
        if k == 0:
            ex.step(1)               # initialise; then hold the inputs
            man.slave_real_values(idx, [refs[x] for x in inputs], list(inputs.values()))
            continue
        t0 = time.perf_counter()
        ok = ex.step(1)
        obs.last_real_values(idx, out_refs)
        if not ok:
            raise RuntimeError("libcosim step failed")
        if k >= args.warmup:
            times.append(time.perf_counter() - t0)
    return _summary(times, None)


def _combine(runs: list[dict]) -> dict:
    """Median over repeats of each repeat's mean (and the spread)."""
    means = [r["mean_ms"] for r in runs]
    return {"mean_ms": statistics.median(means), "repeat_means_ms": means,
            "median_step_ms": statistics.median(r["median_ms"] for r in runs), "steps": runs[0]["steps"],
            "substeps_per_step": runs[0]["substeps_per_step"]}


def _git_state() -> dict:
    """Commit of the working tree and whether it has uncommitted changes (the core may be in flux)."""
    def git(*a):
        return subprocess.run(["git", *a], cwd=HERE, capture_output=True, text=True, timeout=10).stdout.strip()
    try:
        return {"commit": git("rev-parse", "--short", "HEAD"), "dirty": bool(git("status", "--porcelain", "-uno"))}
    except (OSError, subprocess.SubprocessError):
        return {}


def _summary(times: list[float], substeps) -> dict:
    ms = [1e3 * t for t in times]
    return {"steps": len(ms), "mean_ms": statistics.fmean(ms), "median_ms": statistics.median(ms),
            "min_ms": min(ms), "substeps_per_step": substeps}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="cosine-sloshing")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--device", default="cpu")
    p.add_argument("--sim-time", type=float, default=0.1, help="simulated time per run [s] (default 0.1)")
    p.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.01], help="communication steps [s]")
    p.add_argument("--warmup", type=int, default=3, help="untimed steps first (kernel loads)")
    p.add_argument("--repeat", type=int, default=3, help="rounds of all variants (median reported)")
    p.add_argument("--no-libcosim", action="store_true")
    p.add_argument("--quick", action="store_true", help="coarse spacing (numerics.spacing=0.004), 0.05 s, 1 repeat")
    p.add_argument("--json", type=Path, default=HERE / "results" / "fmi.json")
    args = p.parse_args(argv)
    if args.quick:
        args.overrides = ["numerics.spacing=0.004", *args.overrides]
        args.sim_time = 0.05
        args.repeat = 1
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    from warp_isph.adapters.fmi import build_fmu

    case = _case(args)
    _set_inputs_for(case)
    sim_info = {"case": case.name, "overrides": args.overrides, "spacing_m": case.data["numerics"]["spacing"],
                "inputs": _all_inputs(), "repeats": args.repeat,
                "statistic": "per variant: mean ms per communication step of each repeat, then the median "
                             "over the repeats (variants interleaved, the machine may be shared)"}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_fmu(args.case, tmp / "tank.fmu", args.overrides)
        marshal = bench_marshalling(fmu, tmp)
        for h in args.steps:
            n = max(5, int(round(args.sim_time / h)))
            runs: dict[str, list[dict]] = {}
            for rep in range(args.repeat):
                runs.setdefault("core", []).append(bench_core(args, h, n))
                runs.setdefault("python", []).append(bench_python(args, h, n))
                runs.setdefault("fmpy", []).append(bench_fmpy(args, fmu, h, n, tmp / f"r{rep}"))
                if not args.no_libcosim:
                    try:
                        runs.setdefault("libcosim", []).append(bench_libcosim(args, fmu, h, n))
                    except ImportError:
                        args.no_libcosim = True
            row = {name: _combine(rs) for name, rs in runs.items()}
            py = row["python"]["mean_ms"]
            row["overhead_ms"] = {
                "adapter (python - core)": py - row["core"]["mean_ms"],
                "fmu layer (fmpy - python)": row["fmpy"]["mean_ms"] - py,
                **({"fmu layer (libcosim - python)": row["libcosim"]["mean_ms"] - py} if "libcosim" in row else {}),
            }
            results[f"{h:g}"] = row
    from warp_isph.runner import Simulation

    model = Simulation(case, args.device).model
    out = {
        "benchmark": "FMI co-simulation, wall time per communication step",
        **sim_info, "fluid_particles": model.n_fluid, "wall_particles": model.n_wall,
        "device": str(model.device), "warp_version": wp.__version__, "python": sys.version.split()[0],
        "machine": platform.platform(), "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "git": _git_state(),
        "fmu_marshalling": marshal,
        "results": results,
    }
    print(f"{case.name}: {model.n_fluid} fluid + {model.n_wall} wall particles, {model.device}")
    print(f"{'h [s]':>7} {'variant':>9} {'mean ms':>9} {'median':>9} {'substeps':>9}")
    for h, row in results.items():
        for name in ("core", "python", "fmpy", "libcosim"):
            if name in row:
                r = row[name]
                sub = f"{r['substeps_per_step']:.2f}" if r["substeps_per_step"] is not None else "-"
                print(f"{h:>7} {name:>9} {r['mean_ms']:9.2f} {r['median_step_ms']:9.2f} {sub:>9}")
        for k, v in row["overhead_ms"].items():
            print(f"{'':>7} {k}: {v:+.2f} ms per step")
    print(f"FMU marshalling alone: fmi2SetReal(18 inputs) {marshal['set_18_inputs_ms']:.3f} ms, "
          f"fmi2GetReal({marshal['outputs']} outputs) {marshal['get_outputs_ms']:.3f} ms")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
