"""Helpers shared by the moving-tank case validations (sway_sloshing.py, spheric10.py, pitch3d.py).

Runs go through the same path as ``warp-isph run`` (:func:`warp_isph.runner.run_case`)
into ``runs/validation/<name>/`` (git-ignored); ``--reuse`` analyses a completed
run found there instead of running it again.
"""

from __future__ import annotations

import csv
import json
import logging
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "validation" / "results"
REF = ROOT / "validation" / "ref"
RUNS = ROOT / "runs" / "validation"
log = logging.getLogger("validation")


def quiet_warp():
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    wp.init()


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A warp_isph output CSV ('#' header lines, then a named header row) as columns."""
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    names, data = rows[0], np.array(rows[1:], dtype=np.float64)
    return {n: data[:, k] for k, n in enumerate(names)}


def read_ref(path: Path) -> dict[str, np.ndarray]:
    """A reference CSV of validation/ref/ ('#' source lines, a header row, numbers)."""
    return read_csv(path)


def run(case_name: str, overrides: list[str], out_name: str, reuse: bool) -> tuple[Path, dict, float]:
    """Run a built-in case with overrides into runs/validation/<out_name>; returns
    (folder, summary, wall time [s]). With ``reuse`` a completed run of the same
    resolved case is read back instead. The summary gains ``code``: the engine's
    git state when the run started (:func:`code_state`, kept in validation_code.json)."""
    from warp_isph.case import Case
    from warp_isph.runner import run_case

    case = Case.load(case_name, overrides=overrides)
    out = RUNS / out_name
    summ = out / "summary.json"
    stamp = out / "validation_case.json"
    if reuse and summ.is_file():
        s = json.loads(summ.read_text())
        same = stamp.is_file() and json.loads(stamp.read_text()) == case.to_dict()
        same = same or (not stamp.is_file() and s.get("case") == case.name
                        and s.get("spacing_m") == case.data["numerics"]["spacing"]
                        and abs(s.get("simulated_time_s", 0.0) - case.data["numerics"]["end_time"]) < 1e-9)
        if s.get("status") == "completed" and same:
            log.info("%s: reusing the completed run in %s", out_name, out)
            code = out / "validation_code.json"
            s["code"] = json.loads(code.read_text()) if code.is_file() else "unknown (run outside this script)"
            return out, s, float(s["wall_time_s"])
    out.mkdir(parents=True, exist_ok=True)
    stamp.write_text(json.dumps(case.to_dict(), indent=1))
    code = code_state()
    (out / "validation_code.json").write_text(json.dumps(code, indent=1))
    log.info("%s: running %s (%s) into %s", out_name, case_name, " ".join(overrides) or "as built in", out)
    t0 = time.perf_counter()
    s = run_case(case, out, progress=False)
    wall = time.perf_counter() - t0
    if s["status"] != "completed":
        raise RuntimeError(f"{out_name}: the run {s['status']}: {s.get('reason')}")
    s["code"] = code
    return out, s, wall


def write_json(name: str, data: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n")
    return path


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


def code_state() -> dict:
    """The git commit and whether the engine's files differ from it (runs can see uncommitted work)."""
    import hashlib
    import subprocess

    def git(*args):
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.SubprocessError):
            return ""

    import warp_isph

    pkg = Path(warp_isph.__file__).resolve().parent.parent
    if pkg != ROOT:     # a frozen copy of a commit's engine on PYTHONPATH (runs isolated from work in progress)
        stamp = pkg / "SNAPSHOT_COMMIT"
        commit = stamp.read_text().strip() if stamp.is_file() else "unknown"
        return {"commit": commit, "engine_uncommitted_changes": False, "engine_diff_sha1": None,
                "engine_path": str(pkg), "note": "engine imported from a git-archive snapshot of this commit"}
    diff = git("diff", "HEAD", "--", "warp_isph")
    return {"commit": git("rev-parse", "HEAD").strip(),
            "engine_uncommitted_changes": bool(diff),
            "engine_diff_sha1": hashlib.sha1(diff.encode()).hexdigest() if diff else None}


def still_water_probes(case_name: str, overrides: list[str], steps: int = 3) -> dict[str, float]:
    """The case's probe readings on still water (motion removed) after a few steps, once the
    particles carry their summation density (a wave probe reads differently at t = 0, where
    the density is still the lattice's reference value everywhere)."""
    from warp_isph.case import Case
    from warp_isph.runner import Simulation

    d = Case.load(case_name, overrides).to_dict()
    d["motion"] = {}
    sim = Simulation(Case.from_dict(d, f"{case_name} (still water)"), "cpu")
    for _ in range(steps):
        sim.step(sim.stable_dt())
    return sim.probes.evaluate(sim.state)


def add_variant_options(parser) -> None:
    """``--set KEY=VALUE`` (repeatable, into ``extra``) and ``--tag NAME``: a variant of a
    validation case, run into its own folder and result file."""
    parser.add_argument("--set", dest="extra", action="append", default=[], metavar="KEY=VALUE",
                        help='extra case override (repeatable), e.g. numerics.kernel="wendland"')
    parser.add_argument("--tag", default="", help="suffix of the run folders and the result file (with --set)")
