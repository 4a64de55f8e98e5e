"""Measurements of a Warp solver beside its phase timings: the last PPE re-solved from a cold
start, kernel launches per phase, and (CUDA) two steps replayed as a CUDA graph."""

from __future__ import annotations

import math
import time

import numpy as np

from benchmarks.cases import COLUMNS

EPS_TARGETS = (1e-6, 1e-5, 1e-4)


def cold_start(solver, tol: float, dt: float, state_in) -> dict:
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


def count_launches(solver, sa, sb, control, dt) -> dict:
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


def graph_check(solver, sa, sb, control, dt: float) -> dict:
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
