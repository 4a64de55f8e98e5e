"""Helpers the benchmark scripts share: Warp kept quiet, the commit measured, the machine, the JSON written.

A script run as ``python benchmarks/<name>.py`` finds this module beside it (``from common
import ...``), as the validation scripts find ``validation/common.py``.
"""

from __future__ import annotations

import json
import platform
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def quiet_warp():
    """Import Warp with its own messages at warnings and worse; returns the module."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    return wp


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True, timeout=10).stdout.strip()


def commit() -> str:
    """The short commit of the checkout that is measured ('' outside a git checkout)."""
    return _git("rev-parse", "--short", "HEAD")


def git_state() -> dict:
    """The commit and whether the working tree has uncommitted changes ({} where git does not answer)."""
    try:
        return {"commit": commit(), "dirty": bool(_git("status", "--porcelain", "-uno"))}
    except (OSError, subprocess.SubprocessError):
        return {}


def processor() -> str:
    """The processor's name, else the machine type (e.g. ``x86_64``)."""
    return platform.processor() or platform.machine()


def write_json(path: Path, data: dict) -> Path:
    """``data`` as indented JSON into ``path`` (its folder made); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))
    return path
