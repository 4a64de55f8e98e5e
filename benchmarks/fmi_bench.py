"""FMI co-simulation benchmark: wall time per communication step, and the cost of each layer.

For communication steps of 1 ms and 10 ms the same steps (same case, same
constant inputs, hence the same solver sub-steps) run three ways:

* ``python``: :class:`warp_isph.adapters.fmi.TankCoSimulation` --
  ``set_inputs`` (all 18), ``do_step``, ``get_outputs``;
* ``fmpy``: the FMU of :func:`~warp_isph.adapters.fmi.build_fmu` under
  fmpy's ``FMU2Slave`` -- ``fmi2SetReal`` (18 inputs), ``fmi2DoStep``,
  ``fmi2GetReal`` (all outputs);
* ``libcosim``: the same FMU in a libcosimpy execution -- ``step(1)`` and a
  last-value observer read of every output (inputs held by an override
  manipulator, which libcosim sets before every step).

The FMU runs in this process, so the layers are timed from the inside too
(``Simulation.advance`` and ``TankCoSimulation.do_step`` are wrapped with
timers during the runs). Per communication step that gives, free of the
solver's run-to-run noise on a shared machine:

* ``solver``: time in ``Simulation.advance`` (the sub-steps);
* ``adapter``: ``TankCoSimulation.do_step`` minus ``solver`` (motion
  conversion, the failure guards ``Simulation.check``, loads and probes), plus
  ``set_inputs`` / ``get_outputs`` for the Python variant;
* ``fmu layer``: the host's whole communication step minus the time in
  ``TankCoSimulation.do_step`` (pythonfmu's C++/Python marshalling, the
  slave's own checks, and for libcosim the master's bookkeeping).

``fmi2SetReal`` of the 18 inputs and ``fmi2GetReal`` of all outputs are also
timed alone (2000 calls). Each variant runs ``--repeat`` times, interleaved;
the table gives medians over the repeats.

Usage: ``python benchmarks/fmi_bench.py [--case cosine-sloshing] [--set k=v] [--sim-time 0.1]
[--device cpu] [--repeat 3] [--quick]``. Prints a table and writes ``benchmarks/results/fmi.json``.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import sys
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

from common import RESULTS, git_state, processor, quiet_warp, write_json  # benchmarks/common.py, beside this script

# held inputs: a small translation and rotation in the tank's plane (3D: all six dof)
TRANSLATION = {"pose": 0.002, "vel": 0.01, "acc": 0.3}
ROTATION = {"pose": 0.01, "vel": 0.02, "acc": 0.05}


def inputs_for(case) -> dict[str, float]:
    from warp_isph.adapters.fmi import DOFS, INPUT_NAMES

    size = case.data["tank"]["size"]
    plane = case.data["tank"]["plane"] if len(size) == 2 else "xyz"
    moving = {"xz": ("surge", "pitch"), "yz": ("sway", "roll")}.get(plane, DOFS)
    out = {n: 0.0 for n in INPUT_NAMES}
    for dof in moving:
        if dof == "heave":
            continue
        amp = ROTATION if dof in ("roll", "pitch", "yaw") else TRANSLATION
        out[dof], out[f"{dof}_vel"], out[f"{dof}_acc"] = amp["pose"], amp["vel"], amp["acc"]
    return out


class Timers:
    """Accumulated wall time of wrapped methods, and per-step records."""

    def __init__(self):
        self.total = {"advance": 0.0, "do_step": 0.0}
        self.steps = 0
        self.substeps = 0

    @contextmanager
    def wrapped(self):
        from warp_isph.adapters.fmi import TankCoSimulation
        from warp_isph.runner import Simulation

        orig_adv, orig_step = Simulation.advance, TankCoSimulation.do_step
        timers = self

        @functools.wraps(orig_adv)
        def advance(sim, *a, **k):
            t0, s0 = time.perf_counter(), sim.steps
            try:
                return orig_adv(sim, *a, **k)
            finally:
                timers.total["advance"] += time.perf_counter() - t0
                timers.substeps += sim.steps - s0

        @functools.wraps(orig_step)
        def do_step(cs, *a, **k):
            t0 = time.perf_counter()
            try:
                return orig_step(cs, *a, **k)
            finally:
                timers.total["do_step"] += time.perf_counter() - t0

        Simulation.advance, TankCoSimulation.do_step = advance, do_step
        try:
            yield self
        finally:
            Simulation.advance, TankCoSimulation.do_step = orig_adv, orig_step

    def reset(self):
        self.total = {"advance": 0.0, "do_step": 0.0}
        self.substeps = 0


def _timed(timers: Timers, n: int, warmup: int, step, first: int = 0) -> float:
    """Run ``step(k)`` for k = first .. n + warmup - 1 inside ``timers.wrapped()``; the host wall
    time [s] of the last ``n`` calls (the timers restart at k = warmup)."""
    with timers.wrapped():
        host = 0.0
        for k in range(first, n + warmup):
            if k == warmup:
                timers.reset()
                host = 0.0
            t0 = time.perf_counter()
            step(k)
            host += time.perf_counter() - t0
    return host


def _result(host_s: float, timers: Timers, n: int) -> dict:
    ms = 1e3 / n
    solver, step = timers.total["advance"] * ms, timers.total["do_step"] * ms
    host = host_s * ms
    return {"step_ms": host, "solver_ms": solver, "adapter_ms": step - solver, "layer_ms": host - step,
            "substeps_per_step": timers.substeps / n, "steps": n}


def bench_python(case, inputs, device, h: float, n: int, warmup: int) -> dict:
    from warp_isph.adapters.fmi import TankCoSimulation

    cs = TankCoSimulation(case, device=device)
    cs.setup(0.0)

    def step(k):
        cs.set_inputs(inputs)
        cs.do_step(k * h, h)
        cs.get_outputs()

    timers = Timers()
    r = _result(_timed(timers, n, warmup, step), timers, n)
    r["adapter_ms"] += r.pop("layer_ms")          # set_inputs / get_outputs belong to the adapter here
    return r


def _fmpy_slave(fmu: Path, inputs, unzip: Path, name: str, device: str | None = None):
    """The FMU unzipped into ``unzip`` and initialised under fmpy (its ``device`` parameter set
    when given): (slave, input references, input values, output references)."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if device is not None:
        s.setString([vr["device"]], [device])
    s.exitInitializationMode()
    out_vr = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return s, [vr[k] for k in inputs], list(inputs.values()), out_vr


def bench_fmpy(fmu: Path, inputs, device, h: float, n: int, warmup: int, tmp: Path) -> dict:
    s, in_vr, in_val, out_vr = _fmpy_slave(fmu, inputs, tmp / f"fmpy_{h}_{time.monotonic_ns()}", "tank", device)

    def step(k):
        s.setReal(in_vr, in_val)
        s.doStep(k * h, h)
        s.getReal(out_vr)

    timers = Timers()
    host = _timed(timers, n, warmup, step)
    s.terminate()
    s.freeInstance()
    return _result(host, timers, n)


def bench_libcosim(fmu: Path, inputs, device, h: float, n: int, warmup: int) -> dict:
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
    ex.string_initial_value(idx, refs["device"], device)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    out_refs = [v.reference for v in variables if v.causality == CosimVariableCausality.OUTPUT.value]
    warmup = max(1, warmup)
    timers = Timers()
    with timers.wrapped():
        assert ex.step(1)              # initialisation and a first step; then hold the inputs
    man.slave_real_values(idx, [refs[x] for x in inputs], list(inputs.values()))

    def step(k):
        if not ex.step(1):
            raise RuntimeError("libcosim step failed")
        obs.last_real_values(idx, out_refs)

    return _result(_timed(timers, n, warmup, step, first=1), timers, n)


def bench_marshalling(fmu: Path, inputs, tmp: Path, calls: int = 2000) -> dict:
    """fmi2SetReal of the 18 inputs and fmi2GetReal of all outputs through pythonfmu, no stepping."""
    s, in_vr, in_val, out_vr = _fmpy_slave(fmu, inputs, tmp / "marshal", "marshal")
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


def _median(runs: list[dict]) -> dict:
    keys = ("step_ms", "solver_ms", "adapter_ms", "layer_ms")
    out = {k: statistics.median(r[k] for r in runs) for k in keys if k in runs[0]}
    out["step_ms_repeats"] = [r["step_ms"] for r in runs]
    out["substeps_per_step"] = runs[0]["substeps_per_step"]
    out["steps"] = runs[0]["steps"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="cosine-sloshing")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--device", default="cpu")
    p.add_argument("--sim-time", type=float, default=0.1, help="simulated time per run [s] (default 0.1)")
    p.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.01], help="communication steps [s]")
    p.add_argument("--warmup", type=int, default=3, help="untimed steps first (kernel loads)")
    p.add_argument("--repeat", type=int, default=3, help="rounds of all variants (medians reported)")
    p.add_argument("--no-libcosim", action="store_true")
    p.add_argument("--quick", action="store_true", help="numerics.spacing=0.004, 0.05 s, 1 repeat")
    p.add_argument("--json", type=Path, default=RESULTS / "fmi.json")
    args = p.parse_args(argv)
    if args.quick:
        args.overrides = ["numerics.spacing=0.004", *args.overrides]
        args.sim_time, args.repeat = 0.05, 1
    wp = quiet_warp()
    wp.init()
    from warp_isph.adapters.fmi import build_fmu, prepare_case
    from warp_isph.runner import Simulation

    case = prepare_case(args.case, args.overrides)
    inputs = inputs_for(case)
    model = Simulation(case, args.device).model
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_fmu(args.case, tmp / "tank.fmu", args.overrides)
        marshal = bench_marshalling(fmu, inputs, tmp)
        for h in args.steps:
            n = max(5, int(round(args.sim_time / h)))
            runs: dict[str, list[dict]] = {}
            for _ in range(args.repeat):
                runs.setdefault("python", []).append(bench_python(case, inputs, args.device, h, n, args.warmup))
                runs.setdefault("fmpy", []).append(bench_fmpy(fmu, inputs, args.device, h, n, args.warmup, tmp))
                if not args.no_libcosim:
                    try:
                        runs.setdefault("libcosim", []).append(
                            bench_libcosim(fmu, inputs, args.device, h, n, args.warmup))
                    except ImportError:
                        args.no_libcosim = True
            results[f"{h:g}"] = {name: _median(rs) for name, rs in runs.items()}
    out = {
        "benchmark": "FMI co-simulation, wall time per communication step, by layer",
        "case": case.name, "overrides": args.overrides, "spacing_m": case.data["numerics"]["spacing"],
        "fluid_particles": model.n_fluid, "wall_particles": model.n_wall, "inputs": inputs,
        "repeats": args.repeat, "statistic": "median over the repeats of the mean per communication step",
        "columns": {"step_ms": "the host's whole communication step", "solver_ms": "Simulation.advance",
                    "adapter_ms": "TankCoSimulation.do_step minus the solver (python: + set_inputs/get_outputs)",
                    "layer_ms": "host step minus TankCoSimulation.do_step (pythonfmu, the host)"},
        "device": str(model.device), "warp_version": wp.__version__, "python": sys.version.split()[0],
        "machine": platform.platform(), "processor": processor(),
        "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "git": git_state(),
        "fmu_marshalling": marshal, "results": results,
    }
    print(f"{case.name}: {model.n_fluid} fluid + {model.n_wall} wall particles, {model.device}, "
          f"median of {args.repeat} repeats, ms per communication step")
    print(f"{'h [s]':>7} {'host':>9} {'step':>9} {'solver':>9} {'adapter':>9} {'fmu layer':>10} {'substeps':>9}")
    for h, row in results.items():
        for name, r in row.items():
            layer = f"{r['layer_ms']:10.3f}" if "layer_ms" in r else f"{'-':>10}"
            print(f"{h:>7} {name:>9} {r['step_ms']:9.2f} {r['solver_ms']:9.2f} {r['adapter_ms']:9.3f} {layer} "
                  f"{r['substeps_per_step']:9.2f}")
    print(f"fmi2SetReal(18 inputs) {marshal['set_18_inputs_ms']:.4f} ms, "
          f"fmi2GetReal({marshal['outputs']} outputs) {marshal['get_outputs_ms']:.4f} ms")
    print(f"wrote {write_json(args.json, out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
