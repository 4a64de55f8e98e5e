"""Helpers shared by the validation scripts: run a case, read its CSV outputs, write results.

Runs go through the same path as ``warp-isph run`` (:func:`warp_isph.runner.run_case`)
into ``runs/validation/<name>/`` (git-ignored); ``--reuse`` analyses a completed
run found there instead of running it again.

A result file (``validation/results/<name>.json``) records the commit of the code
that made it, and is written only from a committed tree: the git state is taken
when a script starts (:data:`START_STATE`), and :func:`write_result` refuses when
the engine, the adapters or the validation scripts differed from that commit then.
"""

from __future__ import annotations

import csv
import json
import logging
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "validation" / "results"
REF = ROOT / "validation" / "ref"
RUNS = ROOT / "runs" / "validation"
# what must be committed for a result to be written (the results themselves are written by it)
CODE_PATHS = ("warp_isph", "adapters", "validation", "pyproject.toml")
log = logging.getLogger("validation")


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return ""


def code_state() -> dict:
    """The git commit and the code files that differ from it (tracked changes and new files
    under CODE_PATHS, result files and run folders aside)."""
    status = _git("status", "--porcelain", "--", *CODE_PATHS)
    dirty = sorted(line[3:] for line in status.splitlines()
                   if line[3:] and not line[3:].startswith("validation/results/"))
    return {"commit": _git("rev-parse", "HEAD").strip() or "unknown", "uncommitted_files": dirty}


START_STATE = code_state()


def runs_of_this_code(name: str) -> Path:
    """runs/validation/<name>/ for runs that a script resumes or reuses point by point (sweeps, the
    reduced-order tank's identification): emptied first when the code that made its runs
    (its validation_code.json) is not :data:`START_STATE`, so a result never mixes runs of two
    commits; a folder of this code's runs is kept (an interrupted script resumes)."""
    import shutil

    out = RUNS / name
    if out.exists() and not _made_by_this_code(out):
        log.info("%s: runs of other code, removed", out)
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    _stamp_code(out)
    return out


def _made_by_this_code(folder: Path) -> bool:
    """True when ``folder``'s validation_code.json is :data:`START_STATE` (the code of its runs)."""
    code = folder / "validation_code.json"
    return code.is_file() and json.loads(code.read_text()) == START_STATE


def _stamp_code(folder: Path) -> None:
    """Record :data:`START_STATE` as the code of ``folder``'s runs."""
    (folder / "validation_code.json").write_text(json.dumps(START_STATE, indent=1))


def quiet_warp():
    """Warp initialised with its own messages at warnings and worse (no banner)."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    wp.init()


def start(parser, argv=None):
    """The parsed command line (``argv``; None: ``sys.argv``), once logs at INFO go to the console
    as bare messages and Warp is initialised quietly (:func:`quiet_warp`)."""
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    quiet_warp()
    return args


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A warp_isph output CSV or a reference CSV ('#' header lines, then a named header row)."""
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    names, data = rows[0], np.array(rows[1:], dtype=np.float64)
    return {n: data[:, k] for k, n in enumerate(names)}


def read_ref(name: str) -> dict[str, np.ndarray]:
    """A reference CSV of validation/ref/ (its '#' lines name the source)."""
    return read_csv(REF / name)


def run(case_name: str, overrides: list[str], out_name: str, reuse: bool = False) -> tuple[Path, dict, float]:
    """Run a built-in case with overrides into runs/validation/<out_name>; returns
    (folder, summary, wall time [s]). With ``reuse`` a completed run of the same
    resolved case, made by the same commit, is read back instead."""
    from warp_isph.case import Case
    from warp_isph.runner import run_case

    case = Case.load(case_name, overrides=overrides)
    out = RUNS / out_name
    summ = out / "summary.json"
    stamp = out / "validation_case.json"
    if reuse and summ.is_file() and stamp.is_file() and _made_by_this_code(out):
        s = json.loads(summ.read_text())
        same = json.loads(stamp.read_text()) == case.to_dict()
        if s.get("status") == "completed" and same:
            log.info("%s: reusing the completed run in %s", out_name, out)
            return out, s, float(s["wall_time_s"])
    out.mkdir(parents=True, exist_ok=True)
    stamp.write_text(json.dumps(case.to_dict(), indent=1))
    _stamp_code(out)
    log.info("%s: running %s (%s) into %s", out_name, case_name, " ".join(overrides) or "as built in", out)
    t0 = time.perf_counter()
    s = run_case(case, out, progress=False)
    wall = time.perf_counter() - t0
    if s["status"] != "completed":
        raise RuntimeError(f"{out_name}: the run {s['status']}: {s.get('reason')}")
    return out, s, wall


def write_result(name: str, data: dict) -> Path:
    """Write validation/results/<name>.json with the commit that made it; refuse (exit 2,
    the figures already printed by the caller) if the code was not committed when the
    script started."""
    if START_STATE["uncommitted_files"] or START_STATE["commit"] == "unknown":
        files = ", ".join(START_STATE["uncommitted_files"][:8]) or "no git repository"
        print(f"error: not writing validation/results/{name}.json: the script started from uncommitted code "
              f"({files}); commit, then run it again", file=sys.stderr)
        raise SystemExit(2)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    out = {"commit": START_STATE["commit"], **data}
    path.write_text(json.dumps(out, indent=2, default=_jsonable) + "\n")
    return path


def result_path(name: str, suffix: str) -> Path:
    """Where a figure beside a result goes (validation/results/<name><suffix>)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    return RESULTS / f"{name}{suffix}"


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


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
                        help='extra case override (repeatable), e.g. numerics.scheme="seed"')
    parser.add_argument("--tag", default="", help="suffix of the run folders and the result file (with --set)")
