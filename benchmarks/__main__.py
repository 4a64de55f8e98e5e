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
import os
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.cases import CASES, parse_size, size_label
from benchmarks.compare_seed import compare_seed
from benchmarks.machine import machine_info
from benchmarks.tables import exponents, print_tables, ratios, write_report
from benchmarks.workers import spawn, worker_main

HERE = Path(__file__).resolve().parent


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
            write_report(merged, Path(args.json))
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
                    write_report(report, json_path)
    report["finished"] = time.strftime("%Y-%m-%d %H:%M:%S")
    write_report(report, json_path)
    print_tables(report)
    print(f"\nwrote {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
