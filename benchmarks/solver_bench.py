"""Two measurements beside the main table: particle order and the CG's preconditioner.

    python benchmarks/solver_bench.py locality [--case dam-break] [--size 40k] [--flow-time T]
    python benchmarks/solver_bench.py preconditioners [--case dam-break] [--sizes 10k,40k,160k]

``locality``: the step's kernels, each launched again as the step launched it
(the minimum of 7 repeats), with the fluid particles in the lattice order the
model is built in and in a random order (the same cloud): what particle
order costs the pair passes. With ``--flow-time T``: after T seconds of the
flow, the order the particles have then against the same cloud sorted by
hash-grid cell (what reordering them would gain).

``preconditioners``: 8 steps from rest with each preconditioner, then the last
PPE solved again 5 times from the previous step's pressure (the minimum
time); iterations, time per solve, and the relative residual b - A x computed
here against the one the CG reports. The multigrid's PPE is solved twice: with
its coarse-correction factor (``amg_cpu.OVER_CORRECTION``) and as the plain
V-cycle (factor 1, ``multigrid_plain``), in the same run.

One thread (``numerics.threads = 1``); writes ``benchmarks/results/solver.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cases import make_model, parse_size  # noqa: E402
from benchmarks.machine import machine_info  # noqa: E402


def _recorded_step(solver, sa, sb, ctl):
    """One step, returning its launches (kernel, args, kwargs) to launch again."""
    import warp as wp

    rec, orig = [], wp.launch

    def grab(kernel, *a, **k):
        rec.append((kernel, a, k))
        orig(kernel, *a, **k)

    wp.launch = grab
    try:
        solver.step(sa, sb, ctl, solver.stable_dt(sa, ctl))
    finally:
        wp.launch = orig
    return rec


def _permuted(model, state, perm):
    """A copy of ``state`` with the fluid particles in the order ``perm`` (walls as they are)."""
    out = model.state()
    nf = model.n_fluid
    for name in ("particle_x", "particle_v", "particle_rho", "particle_p"):
        a = getattr(state, name).numpy()
        a[:nf] = a[perm]
        getattr(out, name).assign(a)
    out.stable_dt, out.relaxation_dt = state.stable_dt, state.relaxation_dt
    return out


def locality(case: str, n: int, flow_time: float = 0.0) -> dict:
    """``flow_time`` 0: the lattice order against a random one; > 0: after that long a run [s],
    the order the particles then have against the same cloud sorted by hash-grid cell."""
    import warp as wp

    from warp_isph import SolverConfig, SolverISPH

    out = {}
    base_model, _ = make_model(case, 2, n, "cpu")
    base_solver = SolverISPH(base_model, SolverConfig(threads=1))
    s0, s1, c0 = base_model.state(), base_model.state(), base_model.control()
    t = 0.0
    while t < flow_time:
        dt = base_solver.stable_dt(s0, c0)
        base_solver.step(s0, s1, c0, dt)
        s0, s1, t = s1, s0, t + dt
    nf = base_model.n_fluid
    if flow_time > 0.0:
        x = s0.particle_x.numpy()[:nf]
        cell = np.floor((x - x.min(axis=0)) / (2.0 * base_model.h)).astype(np.int64)
        orders = {f"after {flow_time:g} s": np.arange(nf),
                  "sorted by cell": np.lexsort((np.arange(nf), cell[:, 0], cell[:, 1], cell[:, 2]))}
    else:
        orders = {"lattice": np.arange(nf), "random": np.random.default_rng(0).permutation(nf)}
    for order, perm in orders.items():
        model, solver = base_model, SolverISPH(base_model, SolverConfig(threads=1))
        sa, sb, ctl = _permuted(model, s0, perm), model.state(), model.control()
        for _ in range(3):
            solver.step(sa, sb, ctl, solver.stable_dt(sa, ctl))
            sa, sb = sb, sa
        best: dict[str, float] = {}
        rec = _recorded_step(solver, sa, sb, ctl)
        for _ in range(7):
            for kern, a, k in rec:
                t = time.perf_counter()
                wp.launch(kern, *a, **k)
                best[kern.key] = min(best.get(kern.key, 1e9), time.perf_counter() - t)
        out[order] = {"kernels_ms": {k: 1e3 * v for k, v in sorted(best.items(), key=lambda kv: -kv[1])},
                      "sum_ms": 1e3 * sum(best.values())}
        print(f"{order:14s} {out[order]['sum_ms']:8.1f} ms  " +
              " ".join(f"{k}={v:.1f}" for k, v in list(out[order]["kernels_ms"].items())[:6]))
    first, second = list(orders)
    out["ratio"] = f"{second} / {first}"
    out["ratio_value"] = out[second]["sum_ms"] / out[first]["sum_ms"]
    return out


def preconditioners(case: str, n: int) -> dict:
    from warp_isph import SolverConfig, SolverISPH
    from warp_isph.kernels.amg_cpu import OVER_CORRECTION

    model, _ = make_model(case, 2, n, "cpu")
    out = {}
    # the multigrid's PPE solved twice: with its over-correction and as the plain V-cycle (alpha = 1)
    runs = [("jacobi", "jacobi", None), ("sgs", "sgs", None),
            ("multigrid", "multigrid", (("multigrid_plain", 1.0), ("multigrid", OVER_CORRECTION)))]
    for _name, pre, variants in runs:
        solver = SolverISPH(model, SolverConfig(ppe_preconditioner=pre, threads=1))
        s0, s1, ctl = model.state(), model.state(), model.control()
        for _ in range(8):
            solver.step(s0, s1, ctl, solver.stable_dt(s0, ctl))
            s0, s1 = s1, s0
        prev = s1.particle_p.numpy().astype(np.float64)
        for name, alpha in variants or ((pre, None),):
            if alpha is not None:
                solver.cg.amg_correction = alpha
            best = 1e9
            for _ in range(5):
                solver.cg.x.assign(prev)
                t = time.perf_counter()
                solver.cg.solve(solver.ppe_matrix())
                best = min(best, time.perf_counter() - t)
            st = solver.cg.stats()
            mat = solver.ppe_matrix()
            diag, offd, count, col = (a.numpy() for a in (mat.diag, mat.offd, mat.count, mat.col))
            x, b = solver.cg.x.numpy(), solver.cg.b.numpy()
            ax = diag * x + np.array([offd[i, :count[i]].astype(np.float64) @ x[col[i, :count[i]]]
                                      for i in range(len(x))])
            out[name] = {"iterations": st["last_iterations"], "ms_per_solve": 1e3 * best,
                         "ms_per_iteration": 1e3 * best / max(1, st["last_iterations"]),
                         "relative_residual": float(np.linalg.norm(b - ax) / np.linalg.norm(b)),
                         "relative_residual_reported": st["last_relative_residual"]}
            if alpha is not None:
                out[name]["over_correction"] = alpha
            r = out[name]
            print(f"{case} {n:>7d} {name:15s} {r['iterations']:4d} it  {r['ms_per_solve']:8.2f} ms/solve  "
                  f"{r['ms_per_iteration']:.3f} ms/it  |b-Ax|/|b| {r['relative_residual']:.3e} "
                  f"(reported {r['relative_residual_reported']:.3e})")
    out["sgs_over_jacobi_time"] = out["sgs"]["ms_per_solve"] / out["jacobi"]["ms_per_solve"]
    out["multigrid_over_jacobi_time"] = out["multigrid"]["ms_per_solve"] / out["jacobi"]["ms_per_solve"]
    out["multigrid_over_plain_time"] = out["multigrid"]["ms_per_solve"] / out["multigrid_plain"]["ms_per_solve"]
    out["multigrid_fallbacks"] = st["multigrid_fallbacks"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["locality", "preconditioners"])
    p.add_argument("--case", default="dam-break", choices=["hydrostatic", "dam-break"])
    p.add_argument("--size", default="40k", help="locality: fluid particles (2D)")
    p.add_argument("--flow-time", type=float, default=0.0,
                   help="locality: run this long first [s] and compare the order then with a cell sort")
    p.add_argument("--sizes", default="10k,40k,160k", help="preconditioners: fluid particles (2D), comma list")
    p.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "solver.json"))
    args = p.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    path = Path(args.json)
    report = json.loads(path.read_text()) if path.is_file() else {}
    if args.what == "locality":
        key = "locality" if args.flow_time <= 0.0 else f"locality_after_{args.flow_time:g}_s"
        report[key] = {"case": args.case, "size": parse_size(args.size),
                       **locality(args.case, parse_size(args.size), args.flow_time)}
    else:
        report["preconditioners"] = {"case": args.case, "stop": "each preconditioner's default "
                                     "(Jacobi and SGS: density 1e-5; multigrid: relative residual 1e-6)", "runs": {
            str(n): preconditioners(args.case, n) for n in (parse_size(s) for s in args.sizes.split(","))}}
    report["machine"] = machine_info("cpu")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
