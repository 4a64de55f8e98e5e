"""One benchmark run per fresh interpreter: the Warp solver's and the baseline's timed steps, the
result record, the worker entry (``python -m benchmarks --worker SPEC``) and its spawning."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.cases import COLUMNS, PHASES, make_model
from benchmarks.machine import ROOT, quiet, solver_digest
from benchmarks.solver_measures import cold_start, count_launches, graph_check


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def _warp_bytes(*objs) -> int:
    """Bytes of the Warp arrays held by ``objs`` (:func:`warp_isph.memory.held_bytes`: their
    attributes, the warp_isph objects and Warp structs they hold; each array once)."""
    from warp_isph.memory import held_bytes

    seen: set = set()
    return sum(held_bytes(o, seen) for o in objs)


def run_warp(spec: dict) -> dict:
    import warp as wp

    quiet(wp)
    from warp_isph import SolverConfig, SolverISPH

    dev = wp.get_device(spec["device"])
    t0 = time.perf_counter()
    model, geom = make_model(spec["case"], spec["dim"], spec["n"], dev)
    cfg = SolverConfig(ppe_tolerance=spec["tol"], ppe_density_tolerance=spec.get("density_tol", 0.0),
                       threads=int(spec.get("threads", 1)), ppe_preconditioner=spec.get("preconditioner", "jacobi"))
    solver = SolverISPH(model, cfg)
    sa, sb, control = model.state(), model.state(), model.control()
    wp.synchronize_device(dev)
    setup_s = time.perf_counter() - t0
    if spec.get("rho_rest_path"):
        np.save(spec["rho_rest_path"], solver.rho_rest.numpy())
    t0 = time.perf_counter()
    for _ in range(max(0, spec["warmup"] - 1)):
        dt = solver.stable_dt(sa, control)
        solver.step(sa, sb, control, dt)
        sa, sb = sb, sa
    dt = solver.stable_dt(sa, control)
    launches = count_launches(solver, sa, sb, control, dt)
    sa, sb = sb, sa
    wp.synchronize_device(dev)
    warmup_s = time.perf_counter() - t0
    per = {c: [] for c in COLUMNS}
    iters, dts = [], []
    for _ in range(spec["steps"]):
        wp.synchronize_device(dev)
        t = time.perf_counter()
        dt = solver.stable_dt(sa, control)
        per["dt"].append(time.perf_counter() - t)
        for name, fn in solver.phases(sa, sb, control, dt):
            wp.synchronize_device(dev)
            t = time.perf_counter()
            fn()
            wp.synchronize_device(dev)
            per[name].append(time.perf_counter() - t)
        solver.finish_step(sa, sb, dt)
        sa, sb = sb, sa
        iters.append(solver.cg.stats()["last_iterations"])
        dts.append(dt)
    cold = cold_start(solver, spec["tol"], dts[-1], sb) if spec.get("cold", True) else None
    stats = solver.stats()
    mem = {"rss_peak_mb": _rss_mb(), "warp_array_mb": _warp_bytes(solver, sa, sb, control) / 2**20}
    if dev.is_cuda:
        mem["gpu_used_mb"] = (dev.total_memory - dev.free_memory) / 2**20
    p = sa.particle_p.numpy()[: model.n_fluid]
    graph_ctx = (solver, sa, sb, control, dts[-1]) if dev.is_cuda and spec.get("graph", True) else None
    return _result("warp", spec, model, geom, per, iters, dts, mem, setup_s=setup_s, warmup_s=warmup_s,
                   _graph_ctx=graph_ctx,
                   launches=launches, cold=cold, device=str(dev),
                   extra={"solver_digest": solver_digest(), "threads": solver.rows.threads,
                          "cg_failures": stats["failures"], "neighbour_overflow": stats["neighbour_overflow"],
                          "max_neighbours": solver.max_nbrs, "grid_dims": list(solver.grid_dims),
                          "p_max": float(np.max(p)) if len(p) else 0.0})


def run_baseline(spec: dict) -> dict:
    import warp as wp

    quiet(wp)
    from warp_isph import SolverConfig

    from benchmarks.baseline_numpy import BaselineISPH

    t0 = time.perf_counter()
    model, geom = make_model(spec["case"], spec["dim"], spec["n"], "cpu")
    cfg = SolverConfig(ppe_tolerance=spec["tol"], ppe_density_tolerance=spec.get("density_tol", 0.0))
    path = spec.get("rho_rest_path")
    if path and Path(path).exists():
        rho_rest = np.load(path)
    else:
        from warp_isph import SolverISPH

        rho_rest = SolverISPH(model, cfg).rho_rest.numpy()
    base = BaselineISPH(model, rho_rest, cfg)
    state = base.initial_state()
    setup_s = time.perf_counter() - t0
    rss_setup = _rss_mb()
    t0 = time.perf_counter()
    for _ in range(spec["warmup"]):
        state = base.step(state, base.stable_dt(state))
    warmup_s = time.perf_counter() - t0
    per = {c: [] for c in COLUMNS}
    iters, dts = [], []
    for _ in range(spec["steps"]):
        t = time.perf_counter()
        dt = base.stable_dt(state)
        per["dt"].append(time.perf_counter() - t)
        state = base.step(state, dt)
        for name in PHASES:
            per[name].append(base.timings[name])
        iters.append(base.last["cg_iterations"])
        dts.append(dt)
    mem = {"rss_peak_mb": _rss_mb(), "rss_setup_mb": rss_setup}
    p = state["p"][: model.n_fluid]
    return _result("baseline", spec, model, geom, per, iters, dts, mem, setup_s=setup_s, warmup_s=warmup_s,
                   device="cpu (numpy/scipy)", extra={"pairs": base.last["n_pairs"],
                                                      "p_max": float(np.max(p)) if len(p) else 0.0})


def _result(code, spec, model, geom, per, iters, dts, mem, **kw) -> dict:
    ms = {c: 1e3 * float(np.mean(v)) for c, v in per.items()}
    ms_min = {c: 1e3 * float(np.min(v)) for c, v in per.items()}
    step_ms = sum(ms[c] for c in PHASES)
    total_ms = step_ms + ms["dt"]
    it = float(np.mean(iters))
    res = {
        "code": code, "dim": spec["dim"], "case": spec["case"], "size": spec["n"],
        "n_fluid": model.n_fluid, "n_wall": model.n_wall, "n": model.n, "spacing": geom["spacing"],
        "tank": list(geom["size"]), "steps": spec["steps"], "warmup": spec["warmup"], "ppe_tolerance": spec["tol"],
        "ppe_density_tolerance": spec.get("density_tol", 0.0), "ms": ms, "ms_min": ms_min, "total_ms_min": sum(ms_min.values()), "ms_per_step_samples": {c: [1e3 * x for x in v] for c, v in per.items()},
        "step_ms": step_ms, "total_ms": total_ms,
        "cg_iterations": it, "cg_iterations_per_step": iters,
        "cg_ms_per_iteration": ms["cg"] / it if it else None,
        "fluid_particle_steps_per_s": model.n_fluid / (total_ms * 1e-3),
        "dt": dts, "memory": mem,
    }
    extra = kw.pop("extra", {})
    res.update(kw)
    res.update(extra)
    return res


def worker_main(spec: dict) -> int:
    fn = run_warp if spec["code"] == "warp" else run_baseline
    res = fn(spec)
    ctx = res.pop("_graph_ctx", None)
    sys.stdout.write("\n@@RESULT@@" + json.dumps(res) + "\n")
    sys.stdout.flush()
    if ctx is not None:
        # after the result is out: a failed capture must not lose the measurement
        res["graph"] = graph_check(*ctx)
        sys.stdout.write("\n@@RESULT@@" + json.dumps(res) + "\n")
        sys.stdout.flush()
    return 0


def spawn(spec: dict, timeout: float, threads: int = 1) -> dict:
    """Run one measurement in a fresh interpreter; a failure or time-out becomes a note."""
    cmd = [sys.executable, "-m", "benchmarks", "--worker", json.dumps(spec)]
    env = dict(os.environ)
    if threads > 0:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = str(threads)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(ROOT))
    except subprocess.TimeoutExpired:
        return {"skipped": f"timed out after {timeout:.0f} s"}
    for line in proc.stdout.splitlines()[::-1]:
        if line.startswith("@@RESULT@@"):
            res = json.loads(line[len("@@RESULT@@"):])
            res["wall_s"] = time.perf_counter() - t0
            return res
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
    return {"skipped": f"failed (exit {proc.returncode}): " + " | ".join(tail)}
