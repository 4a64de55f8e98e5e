"""USD export benchmark: size, write speed and peak memory of :class:`warp_isph.adapters.usd.UsdWriter`.

Synthetic frames (numpy; no solver), 2D run in the x-z plane, tank frame:

1. bytes per particle per frame and write time per frame (``write()`` including
   its save to disk; mean / median / 95th percentile) at 10 k and 100 k fluid
   particles, one layer and value clips, for the writer's defaults (the points) and for the CLI's
   stage (the points coloured by pressure and the fluid mesh);
2. peak memory (VmHWM, the peak RSS of a fresh process, minus its RSS after imports and a warm-up stage;
   ``tracemalloc`` for the Python-side allocations) of a 2000-frame run with
   value clips against one layer saved every frame and one layer saved only
   at ``close()``.

Usage: ``python benchmarks/usd_bench.py [--quick] [--memory-particles N]``.
Prints a table and writes ``benchmarks/results/usd.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common import RESULTS, processor, write_json  # benchmarks/common.py, beside this script


def _info(n: int, frames: int, interval: float = 0.005):
    from warp_isph.output_frames import RunInfo
    rng = np.random.default_rng(0)
    walls = np.zeros((max(1, n // 10), 3))
    walls[:, 0] = rng.uniform(-0.55, 0.55, len(walls))
    walls[:, 2] = rng.uniform(-0.05, 0.0, len(walls))
    return RunInfo(case_name="usd-bench", dim=2, plane="xz", spacing=1.0 / np.sqrt(n), n_fluid=n,
                   n_wall=len(walls), tank_size=(1.0, 0.8), reference_point=(0.0, 0.0, 0.0),
                   output_interval=interval, wall_positions=walls, end_time=interval * (frames - 1))


class _Frames:
    """Distinct synthetic frames without paying for random numbers every frame."""

    def __init__(self, n: int, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.n = n
        self.x = np.zeros((n, 3))
        self.x[:, 0] = rng.uniform(-0.5, 0.5, n)
        self.x[:, 2] = rng.uniform(0.0, 0.5, n)
        self.v = np.zeros((n, 3))
        self.v[:, 0] = rng.normal(0, 0.1, n)
        self.v[:, 2] = rng.normal(0, 0.1, n)
        self.p = 1000.0 * 9.81 * (0.5 - self.x[:, 2])
        self.rho = 1000.0 + rng.normal(0, 1.0, n)
        self.fs = (self.x[:, 2] > 0.48).astype(np.int32)

    def frame(self, k: int, interval: float):
        from warp_isph.output_frames import Frame
        s = 1e-4 * np.sin(0.1 * k)
        x = self.x.copy()
        x[:, 0] += s * np.cos(7.0 * self.x[:, 2])
        x[:, 2] += s * np.sin(5.0 * self.x[:, 0])
        return Frame(index=k, time=k * interval, positions=x, velocities=self.v * (1.0 + s),
                     pressure=self.p * (1.0 + s), density=self.rho + s, free_surface=self.fs,
                     force=np.array([100.0 * s, 0.0, -4000.0]), moment=np.array([0.0, 10.0 * s, 0.0]))


def _dir_bytes(path: Path, stem: str) -> int:
    total = path.stat().st_size
    clips = path.with_name(stem + "_clips")
    if clips.is_dir():
        total += sum(p.stat().st_size for p in clips.iterdir() if p.is_file())
    return total


def _write_run(path: Path, n: int, frames: int, **kw) -> dict:
    from warp_isph.adapters.usd import UsdWriter
    interval = 0.005
    src = _Frames(n)
    writer = UsdWriter(path, **kw)
    t0 = time.perf_counter()
    writer.open(_info(n, frames, interval))
    t_open = time.perf_counter() - t0
    times = []
    for k in range(frames):
        f = src.frame(k, interval)          # making the frame is not timed
        t = time.perf_counter()
        writer.write(f)
        times.append(time.perf_counter() - t)
    peak_before_close = _peak_rss_mb()
    t = time.perf_counter()
    writer.close()
    t_close = time.perf_counter() - t
    size = _dir_bytes(path, path.stem)
    ts = np.array(times) * 1e3
    return {"particles": n, "frames": frames, "clips": writer.use_clips, "bytes": size,
            "bytes_per_particle_frame": size / (n * frames),
            "write_ms_mean": float(ts.mean()), "write_ms_median": float(np.median(ts)),
            "write_ms_p95": float(np.percentile(ts, 95)), "open_ms": 1e3 * t_open, "close_ms": 1e3 * t_close,
            "peak_rss_before_close_mb": peak_before_close}


def _status_mb(key: str) -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _rss_mb() -> float:
    return _status_mb("VmRSS")


def _peak_rss_mb() -> float:
    """This process's peak RSS. VmHWM, not ru_maxrss: after fork + exec, Linux's ru_maxrss keeps the
    parent's high-water mark when that was larger."""
    peak = _status_mb("VmHWM")
    return peak if peak == peak else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _memory_child(mode: str, n: int, frames: int, out_dir: str) -> dict:
    import tracemalloc

    from pxr import Usd, UsdGeom  # the libraries and their schema registry are not the writer's memory

    import warp_isph.output_frames  # noqa: F401
    from warp_isph.adapters.usd import UsdWriter  # noqa: F401
    warm = Usd.Stage.CreateInMemory()
    UsdGeom.Points.Define(warm, "/P")
    del warm
    base = _rss_mb()
    kw = {"clips": {"clips": True}, "single": {"clips": False}, "single-unflushed": {"clips": False, "flush_every": 0}}[mode]
    tracemalloc.start()
    t0 = time.perf_counter()
    res = _write_run(Path(out_dir) / f"{mode}.usdc", n, frames, chunk_frames=200, **kw)
    wall = time.perf_counter() - t0
    _, py_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    peak = _peak_rss_mb()
    res.update(mode=mode, rss_after_imports_mb=base, peak_rss_mb=peak, peak_rss_delta_mb=peak - base,
               peak_rss_delta_before_close_mb=res["peak_rss_before_close_mb"] - base,
               tracemalloc_peak_mb=py_peak / 2**20, wall_s=wall)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames (a smoke run)")
    ap.add_argument("--memory-particles", type=int, default=5000, help="particles of the 2000-frame runs")
    ap.add_argument("--memory-frames", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=RESULTS / "usd.json")
    ap.add_argument("--memory-child", nargs=4, metavar=("MODE", "N", "FRAMES", "DIR"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child:
        mode, n, frames, d = args.memory_child
        json.dump(_memory_child(mode, int(n), int(frames), d), sys.stdout)
        return 0

    import pxr
    from pxr import Usd
    tmp = Path(tempfile.mkdtemp(prefix="usd_bench_"))
    results = {"machine": {"python": platform.python_version(), "usd": ".".join(map(str, Usd.GetVersion())),
                           "cpu": processor(), "cores": os.cpu_count(),
                           "load_average_at_start": os.getloadavg()[0]},
               "speed": [], "memory": []}
    del pxr
    try:
        frames = {10_000: 20 if args.quick else 200, 100_000: 10 if args.quick else 60}
        styles = {"points": {}, "cli": {"color_by": "pressure"}}   # cli: coloured points + the fluid mesh
        for n, nf in frames.items():
            for clips, style in ((False, "points"), (True, "points"), (False, "cli"), (True, "cli")):
                r = _write_run(tmp / f"speed_{n}_{clips}.usdc", n, nf, clips=clips, chunk_frames=50, **styles[style])
                r["style"] = style
                results["speed"].append(r)
                shutil.rmtree(tmp, ignore_errors=True)
                tmp.mkdir()
        mf = 200 if args.quick else args.memory_frames
        for mode in ("clips", "single", "single-unflushed"):
            cmd = [sys.executable, __file__, "--memory-child", mode, str(args.memory_particles), str(mf), str(tmp)]
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            results["memory"].append(json.loads(out))
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    print("USD write speed and size (synthetic 2D frames, write() incl. its save to disk)")
    print("(style points: UsdWriter's defaults; cli: warp-isph run --usd, the points coloured by pressure and the"
          " fluid mesh, a tetrahedron per particle)")
    print(f"{'particles':>10} {'frames':>6} {'style':>6} {'layout':>7} {'B/(particle*frame)':>19} "
          f"{'ms/frame mean':>14} {'median':>7} {'p95':>7} {'close ms':>9}")
    for r in results["speed"]:
        print(f"{r['particles']:>10} {r['frames']:>6} {r['style']:>6} {'clips' if r['clips'] else 'single':>7} "
              f"{r['bytes_per_particle_frame']:>19.2f} {r['write_ms_mean']:>14.2f} {r['write_ms_median']:>7.2f} "
              f"{r['write_ms_p95']:>7.2f} {r['close_ms']:>9.1f}")
    print(f"\nPeak memory of a {mf}-frame run, {args.memory_particles} particles (fresh process each)")
    print("(peak RSS over the RSS after imports; 'writing' = before close(), 'with close' includes the"
          " compaction, whose reads of the mapped file count as RSS)")
    print(f"{'mode':>17} {'writing MB':>11} {'with close MB':>14} {'tracemalloc MB':>15} {'file MB':>8} "
          f"{'ms/frame':>9} {'close ms':>9}")
    for r in results["memory"]:
        print(f"{r['mode']:>17} {r['peak_rss_delta_before_close_mb']:>11.1f} {r['peak_rss_delta_mb']:>14.1f} "
              f"{r['tracemalloc_peak_mb']:>15.2f} {r['bytes'] / 1e6:>8.1f} {r['write_ms_mean']:>9.2f} "
              f"{r['close_ms']:>9.1f}")
    print(f"\nwrote {write_json(args.out, results)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
