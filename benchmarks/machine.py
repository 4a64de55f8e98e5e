"""The machine and checkout a benchmark measures: CPU, memory, library versions, git commit, solver sources."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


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

        quiet(wp)
        info["warp"] = wp.__version__
        if device.startswith("cuda"):
            d = wp.get_device(device)
            info["gpu"] = d.name
            info["gpu_memory_bytes"] = int(d.total_memory)
    except Exception as exc:  # noqa: BLE001 - the machine record must not stop the run
        info["warp_error"] = str(exc)
    return info


def quiet(wp) -> None:
    wp.config.quiet = True
    if hasattr(wp.config, "log_level") and hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING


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
