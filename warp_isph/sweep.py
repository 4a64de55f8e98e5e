"""Parameter sweeps: many runs of one case, each a point of a grid, on a Dask cluster.

``warp-isph sweep CASE --vary KEY=V1,V2 | KEY=START:STOP:N [--vary ...] [--zip] [--set KEY=VALUE]
--out DIR [--workers N | --scheduler ADDRESS]``: the cartesian product of the ``--vary``
lists (zipped with ``--zip``), each point a normal run (:func:`warp_isph.runner.run_case`)
in its own folder ``DIR/<key>=<value>__...`` with every output of ``warp-isph run``.

* Cluster: a :class:`distributed.LocalCluster` of single-threaded worker processes
  (``--workers``, default one per core) started and stopped here, or an existing
  scheduler (``--scheduler tcp://HOST:PORT``), or a :class:`distributed.Client` in Python.
* Restart: ``DIR/sweep.json`` records the case (its path and resolved content: a moved case file
  or folder still matches), the overrides and the grid; the same
  command again skips completed points and resumes interrupted ones from their
  checkpoints (each point checkpoints every tenth of its end time). A point that fails is
  recorded with its reason; the others go on. A worker that dies has its point run again
  (Dask reschedules it; the point's own checkpoint and lock keep that safe). Ctrl-C cancels
  what is queued and keeps every completed point.
* Results: ``DIR/sweep.csv`` and plots (:mod:`warp_isph.sweep_results`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .errors import CaseError
from .run_files import read_json, read_summary

log = logging.getLogger(__name__)

SWEEP_FORMAT = "warp_isph sweep/1"
CHECKPOINTS_PER_RUN = 10


def parse_vary(text: str) -> tuple[str, list[float | str]]:
    """``KEY=V1,V2,...`` or ``KEY=START:STOP:N`` (N values, both ends included) -> (key, values).

    Values are numbers where they parse as numbers, else strings. CaseError for a missing ``=``,
    an empty list, or a range that is not START:STOP:N with N >= 1 an integer.
    """
    if "=" not in text:
        raise CaseError(f"--vary {text!r}: expected KEY=V1,V2,... or KEY=START:STOP:N")
    key, _, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not key or not spec:
        raise CaseError(f"--vary {text!r}: empty key or value list; allowed: KEY=V1,V2,... or KEY=START:STOP:N")
    if ":" in spec:
        parts = spec.split(":")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except (ValueError, IndexError):
            count = 0
        if len(parts) != 3 or count < 1 or not (math.isfinite(start) and math.isfinite(stop)):
            raise CaseError(f"--vary {text!r}: a range is START:STOP:N with numbers START, STOP and an integer "
                            "N >= 1")
        return key, [float(v) for v in np.linspace(start, stop, count)]
    values = [v.strip() for v in spec.split(",")]
    if any(not v for v in values):
        raise CaseError(f"--vary {text!r}: an empty value in the list")
    return key, [_number(v) for v in values]


def _number(v: str) -> float | str:
    try:
        x = float(v)
    except ValueError:
        return v
    return x if math.isfinite(x) else v


def grid(vary: Sequence[tuple[str, Sequence]], zipped: bool = False) -> list[dict]:
    """The points: the cartesian product of the lists (the first key varying slowest), or
    with ``zipped`` the lists side by side (CaseError unless of equal length)."""
    if not vary:
        raise CaseError("sweep: give at least one --vary KEY=VALUES")
    keys = [k for k, _ in vary]
    if len(set(keys)) != len(keys):
        raise CaseError(f"sweep: a key is varied twice ({', '.join(keys)})")
    lists = [list(v) for _, v in vary]
    if zipped:
        if len({len(v) for v in lists}) != 1:
            raise CaseError("--zip: the --vary lists have unequal lengths ("
                            + ", ".join(f"{k}: {len(v)}" for k, v in zip(keys, lists)) + ")")
        return [dict(zip(keys, vals)) for vals in zip(*lists)]
    points = [{}]
    for k, vals in zip(keys, lists):
        points = [{**p, k: v} for p in points for v in vals]
    return points


def _text(v) -> str:
    return f"{v:.10g}" if isinstance(v, float) else str(v)


def point_name(point: dict) -> str:
    """The point's folder name: ``key=value`` joined by ``__`` (unsafe characters replaced)."""
    return "__".join(re.sub(r"[^A-Za-z0-9._+=-]", "-", f"{k}={_text(v)}") for k, v in point.items())


def point_overrides(point: dict) -> list[str]:
    """The ``--set`` strings of a point."""
    return [f"{k}={_text(v) if not isinstance(v, str) else json.dumps(v)}" for k, v in point.items()]


def plan(case: str, vary: Sequence[tuple[str, Sequence]], out_dir: Path, overrides: Sequence[str] = (),
         zipped: bool = False) -> dict:
    """Check every point's case (nothing runs) and write or compare ``out_dir/sweep.json``.

    CaseError for a key or value a point's case refuses (the point is named), or for an
    ``out_dir`` that holds a different sweep.
    """
    from .case import Case

    points = grid(vary, zipped)
    names = [point_name(p) for p in points]
    if len(set(names)) != len(names):
        raise CaseError("sweep: two points have the same values")
    for p in points:
        try:
            Case.load(case, [*overrides, *point_overrides(p)])
        except CaseError as exc:
            raise CaseError(f"sweep point {point_name(p)}: {exc}") from None
    spec = {"format": SWEEP_FORMAT, "case": case, "overrides": list(overrides), "zip": bool(zipped),
            "vary": [[k, list(v)] for k, v in vary], "points": [{"name": n, "values": p} for n, p in zip(names, points)],
            "case_data": Case.load(case, list(overrides)).to_dict()}
    out_dir = Path(out_dir)
    path = out_dir / "sweep.json"
    if path.is_file():
        old = read_json(path)
        same = old is not None and {k: v for k, v in old.items() if k != "case"} == \
            {k: v for k, v in spec.items() if k != "case"}
        if same and old["case"] != case:      # the same case at another path (a moved folder)
            path.write_text(json.dumps(spec, indent=2))
        elif not same:
            raise CaseError(f"{out_dir}: holds a different sweep (sweep.json: case {old.get('case') if old else '?'}"
                            "); allowed: the same command as before, or another --out")
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(spec, indent=2))
    return spec


def run_point(case: str, overrides: Sequence[str], out_dir: str, device: str = "cpu") -> dict:
    """Run (or finish) one point in ``out_dir`` and return its summary (on a worker).

    A completed point is not run again; an interrupted one resumes from its checkpoint; a
    point whose case or run fails returns ``status: failed`` with the reason.
    """
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    from .case import Case
    from .runner import resume_run, run_case

    out = Path(out_dir)
    prev = read_summary(out)
    if prev.get("status") == "completed":
        return {**prev, "skipped": True}
    try:
        # one thread per point: the sweep puts one point on each worker, one worker on each core
        c = Case.load(case, ["numerics.threads=1", *overrides])
        every = max(c.data["numerics"]["end_time"] / CHECKPOINTS_PER_RUN, 1e-9)
        if (out / "checkpoint.npz").is_file():
            return resume_run(out, device, progress=False, checkpoint_every=every)
        return run_case(c, out, device, progress=False, checkpoint_every=every)
    except CaseError as exc:
        return {"status": "failed", "reason": str(exc)}


def _client(workers: int | None, scheduler: str | None):
    """(client, cluster or None): a LocalCluster started here, or a client of ``scheduler``."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise CaseError("sweep needs Dask: pip install 'warp-isph[sweep]' (dask and distributed)") from None
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise CaseError(f"--scheduler {scheduler}: cannot connect ({exc}); allowed: the address of a running "
                            "dask scheduler, e.g. tcp://host:8786") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


def run_sweep(case: str, vary: Sequence[tuple[str, Sequence]], out_dir: Path, *, overrides: Sequence[str] = (),
              zipped: bool = False, client=None, workers: int | None = None, scheduler: str | None = None,
              device: str = "cpu", steady_periods: int = 3, progress: bool | None = None) -> list[dict]:
    """Run a sweep and return its table (one dict per point, as in ``sweep.csv``).

    client: a :class:`distributed.Client` to use (else a LocalCluster of ``workers`` processes,
    or ``scheduler``'s cluster); steady_periods: forcing periods the load amplitudes are fitted over.
    """
    from .sweep_results import write_results

    out_dir = Path(out_dir)
    spec = plan(case, vary, out_dir, overrides, zipped)
    own = client is None
    cluster = None
    if own:
        client, cluster = _client(workers, scheduler)
    show = _progress(sys.stderr.isatty() if progress is None else progress)
    try:
        log.info("sweep of %s: %d points in %s; dashboard %s", case, len(spec["points"]), out_dir,
                 client.dashboard_link)
        futures = {}
        for p in spec["points"]:
            args = (case, [*overrides, *point_overrides(p["values"])], str(out_dir / p["name"]), device)
            futures[client.submit(run_point, *args, key=f"warp-isph-{p['name']}-{time.time_ns()}", pure=False,
                                  retries=2)] = p["name"]
        summaries = _gather(client, futures, show, client.dashboard_link)
    except KeyboardInterrupt:
        client.cancel(list(futures))
        log.warning("sweep interrupted: queued points cancelled; completed points are kept in %s (run the same "
                    "command to go on)", out_dir)
        raise
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return write_results(spec, summaries, out_dir, steady_periods)


def _gather(client, futures: dict, show: Callable, dashboard: str) -> dict[str, dict]:
    from dask.distributed import as_completed

    done: dict[str, dict] = {}
    t0 = time.perf_counter()
    show(done, len(futures), t0, dashboard)
    for fut in as_completed(list(futures)):
        name = futures[fut]
        try:
            done[name] = fut.result()
        except Exception as exc:  # noqa: BLE001 - a point's crash is that point's failure
            done[name] = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
        show(done, len(futures), t0, dashboard)
    show(done, len(futures), t0, dashboard, end=True)
    return done


def _progress(enabled: bool) -> Callable:
    def show(done: dict, total: int, t0: float, dashboard: str, end: bool = False) -> None:
        if not enabled:
            return
        ok = sum(1 for s in done.values() if s.get("status") == "completed")
        failed = len(done) - ok
        elapsed = time.perf_counter() - t0
        eta = elapsed / len(done) * (total - len(done)) if done else math.nan
        sys.stderr.write(f"\rpoints: {ok} done, {failed} failed, {total - len(done)} to go"
                         + (f", ETA {eta:.0f} s" if math.isfinite(eta) and not end else "")
                         + f"  (dashboard {dashboard})" + ("\n" if end else ""))
        sys.stderr.flush()
    return show
