"""Helpers shared by the validation scripts: run a case, read its CSV outputs, write results."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import warp as wp

wp.config.log_level = wp.LOG_WARNING

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
REF = HERE / "ref"


def run(case: str, overrides: list[str], out: Path) -> dict:
    from warp_isph.case import Case
    from warp_isph.runner import run_case

    t0 = time.perf_counter()
    summary = run_case(Case.load(case, overrides), out, progress=False)
    summary["validation_wall_time_s"] = time.perf_counter() - t0
    return summary


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path) as fh:
        rows = [r for r in fh if not r.startswith("#")]
    reader = csv.reader(rows)
    head = next(reader)
    data = np.array([[float(v) for v in r] for r in reader])
    return {h: data[:, k] for k, h in enumerate(head)}


def read_ref(name: str) -> dict[str, np.ndarray]:
    return read_csv(REF / name)


def write_result(name: str, result: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(result, indent=2, default=float))
    return path
