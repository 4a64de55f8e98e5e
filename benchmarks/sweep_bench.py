"""Sweep throughput: the same points one after another, then on a LocalCluster of N workers.

Both sides run the same ``--points`` points of a case (the seed case at ``--spacing``, each
point a different CFL number so that no two are identical) through
:func:`warp_isph.sweep.run_sweep`: first with a 1-worker cluster (the points one after another),
then with ``--workers`` workers, each in a fresh folder. Throughput = points / wall time; the
ratio is the speed-up the cluster gives on this machine.

Usage: ``python benchmarks/sweep_bench.py [--points 4] [--workers 2] [--spacing 0.0025] [--end 1.0]``.
Prints both and writes ``benchmarks/results/sweep.json``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from common import RESULTS, commit, processor, quiet_warp, write_json  # benchmarks/common.py, beside this script


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=4)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--spacing", type=float, default=0.0025)
    p.add_argument("--end", type=float, default=1.0)
    p.add_argument("--json", type=Path, default=RESULTS / "sweep.json")
    args = p.parse_args(argv)
    quiet_warp()
    from warp_isph.sweep import run_sweep

    cfls = [round(0.20 + 0.01 * k, 4) for k in range(args.points)]
    over = [f"numerics.spacing={args.spacing}", f"numerics.end_time={args.end}", "output.report=false"]
    result = {"commit": commit(), "machine": processor(), "cores": os.cpu_count(),
              "case": "cosine-sloshing", "overrides": over, "points": args.points, "varied": {"numerics.cfl": cfls}}
    root = Path(tempfile.mkdtemp(prefix="sweep_bench_"))
    try:
        for label, workers in (("one_after_another", 1), (f"{args.workers}_workers", args.workers)):
            t0 = time.perf_counter()
            rows = run_sweep("cosine-sloshing", [("numerics.cfl", cfls)], root / label, overrides=over,
                             workers=workers, progress=False)
            wall = time.perf_counter() - t0
            assert all(r["status"] == "completed" for r in rows), rows
            result[label] = {"wall_s": wall, "points_per_hour": 3600.0 * args.points / wall,
                             "run_wall_s_mean": sum(r["wall_time_s"] for r in rows) / len(rows)}
            print(f"{label:20s} {wall:7.1f} s wall, {result[label]['points_per_hour']:7.1f} points/h "
                  f"(a point's own run: {result[label]['run_wall_s_mean']:.1f} s)")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    result["speed_up"] = result["one_after_another"]["wall_s"] / result[f"{args.workers}_workers"]["wall_s"]
    print(f"speed-up with {args.workers} workers: {result['speed_up']:.2f}x")
    write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
