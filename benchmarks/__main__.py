"""``python -m benchmarks``: warp_isph against the numpy/scipy baseline, phase by phase.

For each dimension (2, 3), case (hydrostatic, dam-break) and size (fluid
particles, default 10k, 40k, 160k) it runs, each in a fresh subprocess (so
that the peak RSS is that run's own):

* the Warp solver: ``--warmup`` steps, then ``--steps`` timed steps, every
  phase of ``SolverISPH.phases()`` timed with ``wp.synchronize_device()``
  before and after it; the adaptive time step (``stable_dt``, a host sync) is
  timed as its own column ``dt``; launches per phase are counted on one
  extra (untimed) step; after the timed steps the last PPE system is solved
  again by the same Warp CG from a cold start (p = 0) to the same final
  relative residual (so the same density error, see README) as the
  warm-started solve;
* the baseline (:mod:`benchmarks.baseline_numpy`), the same steps from the
  same start, timed per phase the same way.

It prints tables (plain text) and writes JSON (``--json``, default
``benchmarks/results/bench.json``): ms per step per phase, CG iterations and
ms per iteration, fluid particle-steps per second, peak memory (RSS and
Warp array bytes), the fitted exponent of each phase against N, the speed-up
over the baseline, cold- vs warm-start CG iterations, and the machine.

``--compare-seed DIR_CPU DIR_CUDA`` compares two ``warp-isph run`` output
folders (period of the ``left`` probe, loads) instead: the CPU/CUDA check of
``benchmarks/gpu.sh``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PHASES = ("neighbours", "predictor", "density", "ppe_assembly", "cg", "correction", "loads", "shifting")
COLUMNS = ("dt",) + PHASES
HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# -- cases ---------------------------------------------------------------------
# Spacings are chosen so that the liquid and the tank are whole numbers of
# particle spacings (a lattice that does not fit leaves a gap at the walls).
CASES = ("hydrostatic", "dam-break")


def case_geometry(case: str, dim: int, n_target: int) -> dict:
    """Tank, spacing and fill of a benchmark case with about ``n_target`` fluid particles.

    hydrostatic: the built-in ``hydrostatic`` tank, 0.1 m x 0.065 m, depth
    0.05 m (3D: extruded 0.05 m in y), nu = 1e-4 m^2/s. dam-break: the
    built-in Martin & Moyce column a = 0.1 m in a 0.6 m x 0.2 m tank (3D: a
    cube a^3 in a 0.4 m x 0.1 m x 0.15 m tank), nu = 1e-6 m^2/s.
    """
    if case == "hydrostatic":
        depth = 0.05
        if dim == 2:
            k = max(4, round(math.sqrt(n_target / 2.0)))      # N = 2 k^2
            size = (0.1, 0.065)
        else:
            k = max(4, round((n_target / 2.0) ** (1.0 / 3.0)))  # N = 2 k^3
            size = (0.1, 0.05, 0.065)
        return {"size": size, "spacing": depth / k, "fill": depth, "length": None, "viscosity": 1.0e-4}
    if case == "dam-break":
        a = 0.1
        if dim == 2:
            k = max(4, round(math.sqrt(n_target)))              # N = k^2
            size = (0.6, 0.2)
        else:
            k = max(4, round(n_target ** (1.0 / 3.0)))          # N = k^3
            size = (0.4, 0.1, 0.15)
        return {"size": size, "spacing": a / k, "fill": a, "length": a, "viscosity": 1.0e-6}
    raise SystemExit(f"unknown case {case!r}; allowed: {', '.join(CASES)}")


def make_model(case: str, dim: int, n_target: int, device):
    from warp_isph import ModelBuilder, Tank

    g = case_geometry(case, dim, n_target)
    b = ModelBuilder(Tank(size=g["size"]), g["spacing"], viscosity=g["viscosity"])
    b.fill(g["fill"], length=g["length"])
    return b.finalize(device), g


def parse_size(text: str) -> int:
    t = text.strip().lower()
    mult = 1
    if t.endswith("k"):
        mult, t = 1000, t[:-1]
    elif t.endswith("m"):
        mult, t = 1000000, t[:-1]
    return int(round(float(t) * mult))


def size_label(n: int) -> str:
    if n >= 1000000 and n % 1000000 == 0:
        return f"{n // 1000000}M"
    if n >= 1000 and n % 1000 == 0:
        return f"{n // 1000}k"
    return str(n)


# -- machine -------------------------------------------------------------------
def machine_info(device: str = "cpu") -> dict:
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "logical_cpus": os.cpu_count()}
    try:
        info["cpus_available_to_process"] = len(os.sched_getaffinity(0))
    except AttributeError:
        pass
    try:
        txt = Path("/proc/cpuinfo").read_text()
        models = [ln.split(":", 1)[1].strip() for ln in txt.splitlines() if ln.startswith("model name")]
        info["cpu_model"] = models[0] if models else platform.processor()
        cores = {ln.split(":", 1)[1].strip() for ln in txt.splitlines() if ln.startswith("core id")}
        info["physical_cores_seen"] = len(cores) or None
        mhz = [float(ln.split(":", 1)[1]) for ln in txt.splitlines() if ln.startswith("cpu MHz")]
        if mhz:
            info["cpu_mhz"] = mhz[0]
    except OSError:
        info["cpu_model"] = platform.processor()
    try:
        mem = Path("/proc/meminfo").read_text().splitlines()[0]
        info["mem_total_kb"] = int(mem.split()[1])
    except (OSError, IndexError, ValueError):
        pass
    try:
        info["loadavg"] = list(os.getloadavg())
    except OSError:
        pass
    import scipy

    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "warp_isph"],
                               cwd=ROOT, capture_output=True, text=True, timeout=10)
        info["git_commit"] = head.stdout.strip() or None
        info["warp_isph_modified"] = bool(dirty.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    info["numpy"] = np.__version__
    info["scipy"] = scipy.__version__
    try:
        import warp as wp

        _quiet(wp)
        info["warp"] = wp.__version__
        if device.startswith("cuda"):
            d = wp.get_device(device)
            info["gpu"] = d.name
            info["gpu_memory_bytes"] = int(d.total_memory)
    except Exception as exc:  # noqa: BLE001 - the machine record must not stop the run
        info["warp_error"] = str(exc)
    return info


def _quiet(wp) -> None:
    wp.config.quiet = True
    if hasattr(wp.config, "log_level") and hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def _warp_bytes(*objs) -> int:
    """Bytes of the Warp arrays held by ``objs`` (:func:`warp_isph.memory.held_bytes`: their
    attributes, the warp_isph objects and Warp structs they hold; each array once)."""
    from warp_isph.memory import held_bytes

    seen: set = set()
    return sum(held_bytes(o, seen) for o in objs)


# -- workers -------------------------------------------------------------------
EPS_TARGETS = (1e-6, 1e-5, 1e-4)


def _cold_start(solver, tol: float, dt: float, state_in) -> dict:
    """Warm- vs cold-started solves of the last step's PPE with the solver's own Jacobi CG.

    The last step's system (diag, offd, b) is still in the solver. ``warm``:
    x0 = the previous pressure (Dirichlet rows: their value), as the step
    does; ``cold``: x0 = 0. A residual r of the PPE leaves a relative density
    error of about eps_i = dt^2 |r_i| after the correction (the PPE rows are
    (rho* - rho_rest) / (rho_ref dt^2) and -div u*/dt), so the solves are
    compared (a) at the warm solve's final relative residual and (b) at
    density-error targets eps, with the relative tolerance
    tol = eps / (dt^2 ||b||), which bounds max_i dt^2 |r_i| by eps.
    The solver's arrays are restored afterwards.
    """
    import warp as wp

    cg = solver.cg
    flags0, sc0 = cg.flags.numpy().copy(), cg.sc.numpy().copy()
    x_sol = cg.x.numpy().copy()
    dirichlet = solver.dirichlet.numpy()
    active = dirichlet == 0
    x_warm = np.where(active, state_in.particle_p.numpy().astype(np.float64), solver.p_dir.numpy().astype(np.float64))
    bnorm = float(np.linalg.norm(cg.b.numpy()))
    maxit = max(5000, 20 * int(flags0[1]))

    def solve(x0, rtol):
        if x0 is None:
            cg.x.zero_()
        else:
            cg.x.assign(x0)
        cg.set_tolerance(rtol, maxit)
        wp.synchronize_device(solver.device)
        t0 = time.perf_counter()
        cg.solve(solver.ppe_matrix())
        wp.synchronize_device(solver.device)
        ms = (time.perf_counter() - t0) * 1e3
        f, sc = cg.flags.numpy(), cg.sc.numpy()
        r = cg.r.numpy()[active]
        return {"iterations": int(f[1]), "relative_residual": float(math.sqrt(sc[3] / sc[4])) if sc[4] > 0 else 0.0,
                "density_error_max": float(dt * dt * np.max(np.abs(r), initial=0.0)),
                "density_error_rms": float(dt * dt * np.sqrt(np.mean(r**2))) if len(r) else 0.0,
                "ms": ms, "converged": int(f[1]) < maxit}

    try:
        it_warm = int(flags0[1])
        rel_warm = float(math.sqrt(sc0[3] / sc0[4])) if sc0[4] > 0 else 0.0
        out = {"warm_iterations": it_warm, "warm_relative_residual": rel_warm, "b_norm": bnorm, "dt": dt}
        out["warm_initial"] = solve(x_warm, 1e100)          # 0 iterations: the warm start's own residual
        out["cold_initial"] = solve(None, 1e100)
        out["warm_at_tol"] = solve(x_warm, tol)             # reproduces the step's solve
        out["warm_density_error_max"] = out["warm_at_tol"]["density_error_max"]
        out["cold_same_residual"] = solve(None, max(rel_warm, 1e-300))
        out["cold_same_tolerance"] = solve(None, tol)
        out["density_targets"] = []
        for eps in EPS_TARGETS:
            rtol = eps / (dt * dt * bnorm) if bnorm > 0 else tol
            row = {"eps": eps, "relative_tolerance": rtol, "warm": solve(x_warm, rtol), "cold": solve(None, rtol)}
            if cg.path == "native":
                # the symmetric Gauss-Seidel preconditioner (numerics.ppe_preconditioner = "sgs"), warm
                pre = cg.preconditioner
                cg.preconditioner = "sgs"
                try:
                    row["warm_sgs"] = solve(x_warm, rtol)
                finally:
                    cg.preconditioner = pre
            out["density_targets"].append(row)
    finally:
        cg.x.assign(x_sol)
        cg.flags.assign(flags0)
        cg.sc.assign(sc0)
    c = out["cold_same_residual"]["iterations"]
    out["cold_over_warm"] = c / it_warm if it_warm else None
    return out


def _count_launches(solver, sa, sb, control, dt) -> dict:
    """Run one step with ``wp.launch`` wrapped; launches per phase (+ hash-grid builds)."""
    import warp as wp

    counts: dict[str, int] = {}
    current = ["?"]
    orig_launch = wp.launch
    orig_build = solver.grid.build

    def launch(*a, **k):
        counts[current[0]] = counts.get(current[0], 0) + 1
        return orig_launch(*a, **k)

    def build(*a, **k):
        counts["hash_grid_builds"] = counts.get("hash_grid_builds", 0) + 1
        return orig_build(*a, **k)

    wp.launch = launch
    solver.grid.build = build
    try:
        current[0] = "dt"
        solver.stable_dt(sa, control)
        for name, fn in solver.phases(sa, sb, control, dt):
            current[0] = name
            fn()
        wp.synchronize_device(solver.device)
    finally:
        wp.launch = orig_launch
        del solver.grid.build
    solver.finish_step(sa, sb, dt)
    it = solver.cg.stats()["last_iterations"]
    counts["cg_iterations"] = it
    counts["cg_per_iteration"] = counts.get("cg", 0) / it if it else None
    counts["total"] = sum(v for k, v in counts.items() if k in COLUMNS)
    return counts


def solver_digest() -> str:
    """Short hash of the solver's sources (runs of one benchmark must share it: others may edit them)."""
    import hashlib

    h = hashlib.sha1()
    pkg = ROOT / "warp_isph"
    files = [pkg / rel for rel in ("solver_isph.py", "pressure_solve.py", "builder.py", "config.py", "threads.py",
                                   "timestep.py")] + sorted((pkg / "kernels").glob("*.py"))
    for f in files:
        if f.exists():
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def run_warp(spec: dict) -> dict:
    import warp as wp

    _quiet(wp)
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
    launches = _count_launches(solver, sa, sb, control, dt)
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
    cold = _cold_start(solver, spec["tol"], dts[-1], sb) if spec.get("cold", True) else None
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

    _quiet(wp)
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


def _graph_check(solver, sa, sb, control, dt: float) -> dict:
    """CUDA only: capture two steps (a -> b -> a, fixed dt) in a CUDA graph and time its replay."""
    import warp as wp

    dev = solver.device
    try:
        wp.synchronize_device(dev)
        with wp.ScopedCapture(device=dev) as cap:
            solver.step(sa, sb, control, dt)
            solver.step(sb, sa, control, dt)
        wp.capture_launch(cap.graph)
        wp.synchronize_device(dev)
        reps = 3
        t0 = time.perf_counter()
        for _ in range(reps):
            wp.capture_launch(cap.graph)
        wp.synchronize_device(dev)
        ms = (time.perf_counter() - t0) * 1e3 / (2 * reps)
        it = solver.cg.stats()["last_iterations"]
        return {"captured": True, "ms_per_step": ms, "cg_iterations_last": it,
                "fluid_particle_steps_per_s": solver.model.n_fluid / (ms * 1e-3)}
    except Exception as exc:  # noqa: BLE001 - report why the step cannot be captured
        return {"captured": False, "error": f"{type(exc).__name__}: {exc}"[:500]}


def worker_main(spec: dict) -> int:
    fn = run_warp if spec["code"] == "warp" else run_baseline
    res = fn(spec)
    ctx = res.pop("_graph_ctx", None)
    sys.stdout.write("\n@@RESULT@@" + json.dumps(res) + "\n")
    sys.stdout.flush()
    if ctx is not None:
        # after the result is out: a failed capture must not lose the measurement
        res["graph"] = _graph_check(*ctx)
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


# -- analysis ------------------------------------------------------------------
def fit_exponent(ns, ts) -> float | None:
    pts = [(n, t) for n, t in zip(ns, ts) if n and t and t > 0]
    if len(pts) < 2 or len({n for n, _ in pts}) < 2:
        return None
    x = np.log([n for n, _ in pts])
    y = np.log([t for _, t in pts])
    return float(np.polyfit(x, y, 1)[0])


def exponents(results: list[dict]) -> list[dict]:
    out = []
    groups = {}
    for r in results:
        if "skipped" in r:
            continue
        groups.setdefault((r["code"], r["dim"], r["case"]), []).append(r)
    for (code, dim, case), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["n"])
        for against in ("n", "n_fluid"):
            ns = [r[against] for r in rs]
            row = {"code": code, "dim": dim, "case": case, "against": against, "n": ns}
            for c in COLUMNS:
                row[c] = fit_exponent(ns, [r["ms"][c] for r in rs])
            row["step"] = fit_exponent(ns, [r["step_ms"] for r in rs])
            row["cg_iterations"] = fit_exponent(ns, [r["cg_iterations"] for r in rs])
            row["cg_ms_per_iteration"] = fit_exponent(ns, [r["cg_ms_per_iteration"] for r in rs])
            out.append(row)
    return out


def ratios(results: list[dict]) -> list[dict]:
    by = {}
    for r in results:
        by[(r.get("code"), r.get("dim"), r.get("case"), r.get("size"))] = r
    out = []
    for (code, dim, case, size), w in sorted(by.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if code != "warp" or "skipped" in w:
            continue
        b = by.get(("baseline", dim, case, size))
        row = {"dim": dim, "case": case, "size": size, "n_fluid": w["n_fluid"]}
        if b is None or "skipped" in b:
            row["note"] = (b or {}).get("skipped", "baseline not run")
        else:
            row["speedup_particle_steps"] = w["fluid_particle_steps_per_s"] / b["fluid_particle_steps_per_s"]
            if w.get("total_ms_min") and b.get("total_ms_min"):
                # from the per-phase minima over the timed steps (less sensitive to other load on the machine)
                row["speedup_min"] = b["total_ms_min"] / w["total_ms_min"]
            row["speedup_by_phase"] = {c: (b["ms"][c] / w["ms"][c] if w["ms"][c] > 0 else None) for c in COLUMNS}
            row["speedup_cg_per_iteration"] = (b["cg_ms_per_iteration"] / w["cg_ms_per_iteration"]
                                               if w["cg_ms_per_iteration"] and b["cg_ms_per_iteration"] else None)
            row["cg_iterations_warp"] = w["cg_iterations"]
            row["cg_iterations_baseline"] = b["cg_iterations"]
        out.append(row)
    return out


def _f(v, fmt="{:.1f}"):
    if v is None:
        return "-"
    return fmt.format(v)


def print_tables(report: dict, file=sys.stdout) -> None:
    m = report["machine"]
    p = lambda *a: print(*a, file=file)  # noqa: E731
    p(f"machine: {m.get('cpu_model')} | {m.get('cpus_available_to_process', m.get('logical_cpus'))} CPUs | "
      f"{m.get('gpu', '')} | warp {m.get('warp')} numpy {m.get('numpy')} scipy {m.get('scipy')} | "
      f"python {m.get('python')}")
    digests = sorted({r.get("solver_digest") for r in report["results"] if r.get("solver_digest")})
    p(f"git {str(m.get('git_commit'))[:10]}{' + local changes to warp_isph/' if m.get('warp_isph_modified') else ''}"
      f"; solver sources digest {', '.join(digests) or '-'}; load average at start {m.get('loadavg')}")
    a = report["args"]
    p(f"device {a['device']}, ppe_tolerance {a['tol']:g}, {a['warmup']} warm-up + {a['steps']} timed steps; "
      "ms per step (mean), dt = adaptive time step (host sync)")
    p("")
    hdr = (f"{'code':8s} {'dim':>3s} {'case':11s} {'N_fluid':>8s} {'N_all':>8s} "
           + " ".join(f"{c[:8]:>8s}" for c in COLUMNS)
           + f" {'step':>9s} {'CG it':>6s} {'ms/it':>7s} {'Mps/s':>7s} {'RSS MB':>7s} {'arr MB':>7s}")
    p(hdr)
    p("-" * len(hdr))
    for r in report["results"]:
        if "skipped" in r:
            p(f"{r.get('code', ''):8s} {r.get('dim', ''):>3} {r.get('case', ''):11s} "
              f"{size_label(r.get('size', 0)):>8s}  skipped: {r['skipped']}")
            continue
        p(f"{r['code']:8s} {r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {r['n']:>8d} "
          + " ".join(f"{r['ms'][c]:>8.2f}" for c in COLUMNS)
          + f" {r['total_ms']:>9.1f} {r['cg_iterations']:>6.1f} {_f(r['cg_ms_per_iteration'], '{:.3f}'):>7s}"
          f" {r['fluid_particle_steps_per_s'] / 1e6:>7.3f} {r['memory']['rss_peak_mb']:>7.0f}"
          f" {_f(r['memory'].get('warp_array_mb'), '{:.0f}'):>7s}")
    p("(step = all phases + dt; Mps/s = million fluid particle-steps per second; "
      "arr MB = Warp arrays held by the solver and states)")
    if report["ratios"]:
        p("")
        p("speed-up of warp_isph over the numpy/scipy baseline (fluid particle-steps per second), same steps;")
        p("(min) = from the per-phase minima over the timed steps:")
        p(f"{'dim':>3s} {'case':11s} {'N_fluid':>8s} {'speedup':>8s} {'(min)':>6s} {'CG/it':>7s} {'it W':>6s}"
          f" {'it B':>6s}  by phase")
        for r in report["ratios"]:
            if "note" in r:
                p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d}  baseline skipped: {r['note']}")
                continue
            ph = " ".join(f"{c}={_f(v, '{:.2f}')}" for c, v in r["speedup_by_phase"].items())
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {r['speedup_particle_steps']:>8.2f}"
              f" {_f(r.get('speedup_min'), '{:.2f}'):>6s} {_f(r['speedup_cg_per_iteration'], '{:.2f}'):>7s} {r['cg_iterations_warp']:>6.1f}"
              f" {r['cg_iterations_baseline']:>6.1f}  {ph}")
    if report["exponents"]:
        p("")
        p("fitted exponent b of ms ~ N^b (least squares over the sizes run), N = all particles (N) or the")
        p("fluid particles (Nf: the predictor and correction loop over the fluid; the wall share falls with N):")
        p(f"{'code':8s} {'dim':>3s} {'case':11s} {'N':>2s} " + " ".join(f"{c[:8]:>8s}" for c in COLUMNS)
          + f" {'step':>6s} {'CG it':>6s} {'ms/it':>6s}")
        for e in report["exponents"]:
            against = "Nf" if e.get("against") == "n_fluid" else "N"
            p(f"{e['code']:8s} {e['dim']:>3d} {e['case']:11s} {against:>2s} "
              + " ".join(f"{_f(e[c], '{:.2f}'):>8s}" for c in COLUMNS)
              + f" {_f(e['step'], '{:.2f}'):>6s} {_f(e['cg_iterations'], '{:.2f}'):>6s}"
              f" {_f(e['cg_ms_per_iteration'], '{:.2f}'):>6s}")
    colds = [r for r in report["results"] if r.get("cold")]
    if colds:
        p("")
        p("CG iterations on the last step's PPE, the solver's Jacobi CG: warm start (previous pressure, as the step")
        p("does) vs cold start (p = 0); r0 = initial relative residual; cold stopped at the warm solve's final")
        p("relative residual (same density error, eps = dt^2 |r|); then at density-error targets eps")
        p("(tol = eps / (dt^2 ||b||)), iterations warm/cold[/warm with the SGS preconditioner, CPU]:")
        p(f"{'dim':>3s} {'case':11s} {'N_fluid':>8s} {'r0 warm':>8s} {'warm':>5s} {'cold':>5s} {'ratio':>5s}"
          f" {'eps warm':>9s} " + " ".join(f"{'eps=' + format(e, 'g'):>11s}" for e in EPS_TARGETS))
        for r in colds:
            c = r["cold"]
            cs = c["cold_same_residual"]
            tg = " ".join(f"{t['warm']['iterations']:>4d}/{t['cold']['iterations']:<4d}"
                          + (f"/{t['warm_sgs']['iterations']:<4d}" if "warm_sgs" in t else "")
                          for t in c.get("density_targets", []))
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d} {c['warm_initial']['relative_residual']:>8.1e}"
              f" {c['warm_iterations']:>5d} {cs['iterations']:>5d} {_f(c['cold_over_warm'], '{:.2f}'):>5s}"
              f" {c['warm_density_error_max']:>9.1e} {tg}")
    launches = [r for r in report["results"] if r.get("launches")]
    if launches:
        p("")
        p("kernel launches per step (one counted step):")
        for r in launches:
            L = r["launches"]
            ph = " ".join(f"{c}={L.get(c, 0)}" for c in COLUMNS)
            p(f"{r['dim']:>3d} {r['case']:11s} {r['n_fluid']:>8d}  total {L['total']} ({ph}; hash-grid builds "
              f"{L.get('hash_grid_builds', 0)}); CG: {L.get('cg', 0)} launches for {L['cg_iterations']} iterations"
              f" ({_f(L['cg_per_iteration'], '{:.2f}')} per iteration)")


# -- seed CPU/CUDA comparison ----------------------------------------------------
def _read_csv(path: Path) -> dict:
    """Columns of a warp-isph CSV (``#`` header lines, then a row of names, then numbers)."""
    import csv

    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(ln for ln in fh if not ln.startswith("#")) if r]
    names = [n.strip() for n in rows[0]]
    vals = np.array([[float(v) if v.strip() not in ("", "nan") else np.nan for v in r] for r in rows[1:]])
    vals = vals.reshape(-1, len(names))
    return {n: vals[:, k] for k, n in enumerate(names)}


def _period(t: np.ndarray, y: np.ndarray) -> float | None:
    """Mean period from the upward and downward zero crossings of y - mean(y) (linear interpolation)."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok] - np.mean(y[ok])
    s = np.sign(y)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    if len(idx) < 3:
        return None
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return float(2.0 * np.mean(np.diff(tc)))


def compare_seed(dir_a: str, dir_b: str, json_path: str | None) -> int:
    a, b = Path(dir_a), Path(dir_b)
    la, lb = _read_csv(a / "loads.csv"), _read_csv(b / "loads.csv")
    pa, pb = _read_csv(a / "probes.csv"), _read_csv(b / "probes.csv")
    n = min(len(la["time"]), len(lb["time"]))
    out = {"a": str(a), "b": str(b), "frames": n, "time_match": bool(np.allclose(la["time"][:n], lb["time"][:n]))}
    for d in (a, b):
        try:
            s = json.loads((d / "summary.json").read_text())
            out[f"summary_{d.name}"] = {k: s.get(k) for k in ("status", "device", "steps", "fluid_particles",
                                                               "wall_time_s", "fluid_particle_steps_per_s",
                                                               "ppe_iterations_mean", "sloshing_fit")}
        except (OSError, ValueError):
            pass
    scale = max(float(np.max(np.abs(la[c][:n]))) for c in ("fx", "fz"))
    mscale = max(float(np.max(np.abs(la["my"][:n]))), 1e-30)
    out["loads"] = {c: float(np.max(np.abs(la[c][:n] - lb[c][:n]))) / (mscale if c.startswith("m") else scale)
                    for c in ("fx", "fz", "my")}
    out["load_scale_N"] = scale
    ta, tb = pa["time"][:n], pb["time"][:n]
    per_a, per_b = _period(ta, pa["left"][:n]), _period(tb, pb["left"][:n])
    out["period_a_s"], out["period_b_s"] = per_a, per_b
    out["period_rel_diff"] = abs(per_a - per_b) / per_a if per_a and per_b else None
    out["left_probe_max_diff_m"] = float(np.nanmax(np.abs(pa["left"][:n] - pb["left"][:n])))
    fits = [((out.get(f"summary_{d.name}") or {}).get("sloshing_fit") or {}).get("period_s") for d in (a, b)]
    if all(fits):
        out["period_fit_s"] = fits
        out["period_fit_rel_diff"] = abs(fits[0] - fits[1]) / fits[0]
    tol_period, tol_loads = 1e-4, 1e-3
    per_diffs = [v for v in (out["period_rel_diff"], out.get("period_fit_rel_diff")) if v is not None]
    ok = bool(per_diffs) and max(per_diffs) <= tol_period and max(out["loads"].values()) <= tol_loads
    out["thresholds"] = {"period_rel": tol_period, "loads_rel_to_max": tol_loads}
    out["pass"] = bool(ok)
    print(f"seed case {a.name} vs {b.name}: {n} frames; period {_f(per_a, '{:.6f}')} s vs {_f(per_b, '{:.6f}')} s "
          f"(rel. diff {_f(out['period_rel_diff'], '{:.2e}')}; fitted: {_f(out.get('period_fit_rel_diff'), '{:.2e}')});"
          " max load diff / max load: "
          + ", ".join(f"{c} {v:.2e}" for c, v in out["loads"].items())
          + f"; left probe max diff {out['left_probe_max_diff_m']:.2e} m -> {'PASS' if ok else 'FAIL'}"
          f" (period <= {tol_period:g}, loads <= {tol_loads:g})")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2))
    return 0 if ok else 1


# -- main ----------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="10k,40k,160k", help="fluid particles per run, comma list (10k, 1M, 2500)")
    p.add_argument("--cases", default="hydrostatic,dam-break", help=f"comma list of {', '.join(CASES)}")
    p.add_argument("--dims", default="2,3", help="comma list of 2, 3")
    p.add_argument("--steps", type=int, default=5, help="timed steps per run (default 5)")
    p.add_argument("--warmup", type=int, default=3, help="warm-up steps before timing (default 3, >= 1)")
    p.add_argument("--quick", action="store_true", help="smoke run: sizes 1k,2k, 1 warm-up + 2 timed steps")
    p.add_argument("--device", default="cpu", help="Warp device of the solver (cpu, cuda, cuda:1)")
    p.add_argument("--tol", type=float, default=1e-6, help="numerics.ppe_tolerance of both codes (default 1e-6)")
    p.add_argument("--preconditioner", default="jacobi", choices=["jacobi", "sgs", "multigrid"],
                   help="warp_isph's numerics.ppe_preconditioner (default jacobi, as the baseline's CG)")
    p.add_argument("--density-tol", type=float, default=0.0,
                   help="numerics.ppe_density_tolerance of both codes (default 0: the relative test alone; "
                        "1e-5 is the solver's default stop)")
    p.add_argument("--no-baseline", action="store_true", help="do not run the numpy/scipy baseline")
    p.add_argument("--baseline-max-n", type=int, default=0,
                   help="skip the baseline above this many particles (fluid + wall; 0 = no limit)")
    p.add_argument("--no-cold", action="store_true", help="skip the cold-start CG comparison")
    p.add_argument("--threads", type=int, default=1,
                   help="threads of each run: warp_isph's numerics.threads and the baseline's OMP/OpenBLAS/MKL "
                        "threads (default 1: one core each; 0 = every CPU / leave the libraries' own)")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per run before it is skipped")
    p.add_argument("--json", default=None,
                   help="JSON output path (default benchmarks/results/bench.json; with --compare-seed: none)")
    p.add_argument("--compare-seed", nargs=2, metavar=("DIR_A", "DIR_B"),
                   help="compare two `warp-isph run` output folders (CPU vs CUDA) instead")
    p.add_argument("--from-json", nargs="+", metavar="JSON",
                   help="print the tables of saved runs (several files are merged; exponents over all sizes)")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.worker:
        return worker_main(json.loads(args.worker))
    if args.compare_seed:
        return compare_seed(*args.compare_seed, args.json)
    if args.from_json:
        reports = [json.loads(Path(f).read_text()) for f in args.from_json]
        merged = dict(reports[0])
        merged["results"] = [r for rep in reports for r in rep["results"]]
        merged["ratios"] = ratios(merged["results"])
        merged["exponents"] = exponents(merged["results"])
        print_tables(merged)
        if args.json:
            _write(merged, Path(args.json))
        return 0
    if args.quick:
        args.sizes, args.steps, args.warmup = "1k,2k", 2, 1
    sizes = [parse_size(s) for s in args.sizes.split(",") if s.strip()]
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    dims = [int(d) for d in args.dims.split(",") if d.strip()]
    for c in cases:
        if c not in CASES:
            raise SystemExit(f"--cases: unknown case {c!r}; allowed: {', '.join(CASES)}")
    if any(d not in (2, 3) for d in dims):
        raise SystemExit("--dims: allowed values are 2 and 3")
    args.warmup = max(1, args.warmup)
    report = {"args": {"sizes": sizes, "cases": cases, "dims": dims, "steps": args.steps, "warmup": args.warmup,
                       "device": args.device, "tol": args.tol, "density_tol": args.density_tol,
                       "preconditioner": args.preconditioner,
                       "baseline": not args.no_baseline,
                       "threads": args.threads},
              "machine": machine_info(args.device), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
              "results": []}
    tmp = tempfile.mkdtemp(prefix="warp_isph_bench_")
    json_path = Path(args.json or HERE / "results" / "bench.json")
    for dim in dims:
        for case in cases:
            for n in sizes:
                rho_path = os.path.join(tmp, f"rho_rest_{dim}_{case}_{n}.npy")
                spec = {"dim": dim, "case": case, "n": n, "steps": args.steps, "warmup": args.warmup,
                        "tol": args.tol, "density_tol": args.density_tol, "device": args.device,
                        "threads": args.threads, "preconditioner": args.preconditioner,
                        "rho_rest_path": rho_path,
                        "cold": not args.no_cold}
                todo = ["warp"] + ([] if args.no_baseline else ["baseline"])
                for code in todo:
                    label = f"{code:8s} {dim}D {case:11s} {size_label(n):>5s}"
                    print(f"running {label} ...", file=sys.stderr, flush=True)
                    s = dict(spec, code=code)
                    if code == "baseline":
                        w = report["results"][-1] if report["results"] else {}
                        if args.baseline_max_n and w.get("n", 0) > args.baseline_max_n:
                            res = {"skipped": f"more than --baseline-max-n = {args.baseline_max_n} particles"}
                        else:
                            res = spawn(s, args.timeout, args.threads)
                    else:
                        res = spawn(s, args.timeout, args.threads)
                    if "skipped" in res:
                        res.update(code=code, dim=dim, case=case, size=n)
                        print(f"  {label}: skipped: {res['skipped']}", file=sys.stderr, flush=True)
                    else:
                        print(f"  {label}: {res['total_ms']:.1f} ms/step, {res['cg_iterations']:.0f} CG it, "
                              f"{res['fluid_particle_steps_per_s'] / 1e6:.3f} M particle-steps/s "
                              f"({res['wall_s']:.0f} s)", file=sys.stderr, flush=True)
                    report["results"].append(res)
                    _write(report, json_path)
    report["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    _write(report, json_path)
    print_tables(report)
    print(f"\nwrote {json_path}")
    return 0


def _write(report: dict, path: Path) -> None:
    """Write the JSON (after every run, so an interrupted benchmark keeps what it measured)."""
    report["ratios"] = ratios(report["results"])
    report["exponents"] = exponents(report["results"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(report, indent=1))
    tmp.replace(path)


if __name__ == "__main__":
    sys.exit(main())
