"""The run loop: a :class:`Simulation` built from a case, stepped to output times,
writing CSV (and optional USD) frames, with guards, checkpoints and a summary.

Guards (:meth:`Simulation.check`, at every output frame, one small host read):
NaN/inf in any particle field or in the loads, fluid particles outside the
tank, a pressure solve that hit its iteration limit, a neighbour-list
overflow; and at every step a time step below the floor ``numerics.dt_min``.
Any of them stops the run with ``status: "failed"`` and the reason.

Checkpoints (``checkpoint.npz`` in the output folder, written atomically, with
a readable ``checkpoint.json`` beside it) hold everything needed to continue
bit for bit: particle arrays, the solver's read-out and statistics buffers
(the CG warm start is the state's pressure), time, step counters, the tank
motion's control, the output cursor, the CSV sizes, the accumulated
diagnostics and the resolved case. :func:`resume_run` continues a run from
its checkpoint and appends to its CSVs, which then equal an uninterrupted
run's on the same device.
"""

from __future__ import annotations

import logging
import math
import sys
import time as _time
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np
import warp as wp

from .case import Case
from .errors import CaseError, OutputError, SimulationError
from .output_frames import RunInfo
from .outputs import CsvWriter
from .run_files import (CHECKPOINT_NAME, AppendCsvFile, RunLock, check_continuable, csv_checksum,  # noqa: F401
                        read_checkpoint, read_summary, write_checkpoint, write_json)
from .resume_inputs import file_sha, motion_table_arrays, stored_motion, warn_edited_case
from .run_control import StopFlag, progress_line
from .simulation import DT_FLOOR_FACTOR, START_AT_REST_SPEED, Simulation  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from .output_frames import FrameWriter

log = logging.getLogger(__name__)

_CSV_NAMES = ("loads.csv", "probes.csv")
STALE_OUTPUTS = ("report.png", "animation.mp4", "animation.gif", "animation.usdc", "animation.usda", "animation.usd")
LONG_RUN_STEPS = 1.0e6           # a run estimated to need more steps than this is warned about up front


# -- checkpoint files ------------------------------------------------------------
def history_columns(probe_names: Sequence[str]) -> list[str]:
    """The columns a run keeps in memory for its report and its free-sloshing fit (and its
    checkpoints): time, the probes, the force and the liquid's horizontal centre of gravity."""
    return ["time", *probe_names, "fx", "fy", "fz", "cog_x", "cog_y"]


class _CsvOutputs(CsvWriter):
    """CsvWriter that can continue the files of a checkpointed run."""

    def __init__(self, out_dir, probe_names, units, resume_sizes: dict | None = None,
                 resume_checksums: dict | None = None):
        super().__init__(out_dir, probe_names, units)
        self._resume_sizes = resume_sizes
        self._resume_checksums = resume_checksums

    def open(self, info: RunInfo) -> None:
        if self._resume_sizes is None:
            super().open(info)
            return
        sums = self._resume_checksums or {}
        for name in _CSV_NAMES:          # every file checked before any is cut
            check_continuable(self.out_dir / name, self._resume_sizes[name], sums.get(name))
        self._loads = AppendCsvFile(self.out_dir / "loads.csv", self._resume_sizes["loads.csv"])
        self._probes = AppendCsvFile(self.out_dir / "probes.csv", self._resume_sizes["probes.csv"])

    def sizes(self) -> dict[str, int]:
        return {name: (self.out_dir / name).stat().st_size for name in _CSV_NAMES}

    def checksums(self, sizes: dict[str, int]) -> dict[str, int]:
        """CRC-32 of each CSV's first ``sizes[name]`` bytes."""
        return {name: csv_checksum(self.out_dir / name, sizes[name]) for name in _CSV_NAMES}


# -- the run loop ----------------------------------------------------------------------
def _check_every(value) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and v > 0.0):
        raise CaseError(f"--checkpoint-every: {value!r} is out of range; allowed: a number > 0 [s] of simulated time")
    return v


class _Run:
    def __init__(self, sim: Simulation, out_dir: Path, writers, progress, checkpoint_every, resume=None):
        self.sim = sim
        self.case = sim.case
        self.out_dir = Path(out_dir)
        self.writers = list(writers)
        self.every = checkpoint_every
        self.interval = self.case.data["output"]["interval"]
        self.end = self.case.data["numerics"]["end_time"]
        names = sim.probes.names
        self.names = names
        units = {p.name: "m" for p in sim.probes.waves} | {p.name: "Pa" for p in sim.probes.pressures}
        r = resume or {}
        self.csv = _CsvOutputs(self.out_dir, names, units, r.get("csv"), r.get("csv_crc32"))
        self.show = progress_line(sys.stderr.isatty() if progress is None else progress)
        self.k = int(r.get("next_frame", 0))
        self.frames = int(r.get("frames", 0))
        self.wall_before = float(r.get("wall_time_s", 0.0))
        self.restarts = int(r.get("restarts", 0))
        self.next_ckpt = r.get("next_checkpoint")
        if self.every is not None and (self.next_ckpt is None or r.get("checkpoint_every") != self.every):
            self.next_ckpt = self._following(sim.time)
        self.last_ckpt = r.get("last_checkpoint")
        cols = history_columns(names)
        hist = r.get("history")
        self.history = {c: (list(map(float, hist[:, j])) if hist is not None else []) for j, c in enumerate(cols)}
        self.case_file_sha = r.get("case_file_sha") if resume else file_sha(self.case.source)
        self.wall0 = _time.perf_counter()

    def _frame_time(self, k: int) -> float:
        """Time of output frame k; the frame at the end time is the last."""
        return min(self.end, k * self.interval)

    def _following(self, t: float) -> float:
        return (math.floor(t / self.every + 1e-9) + 1) * self.every

    # checkpoints
    def checkpoint(self) -> None:
        arrays, meta = self.sim.checkpoint_data()
        sizes = self.csv.sizes()
        arrays.update(motion_table_arrays(self.sim.motion))
        cols = list(self.history)
        arrays["history"] = np.array([self.history[c] for c in cols], dtype=np.float64).T.reshape(-1, len(cols))
        meta.update({
            "next_frame": self.k, "frames": self.frames, "csv": sizes, "csv_crc32": self.csv.checksums(sizes),
            "history_columns": cols, "case_file_sha": self.case_file_sha,
            "checkpoint_every": self.every, "next_checkpoint": self.next_ckpt,
            "wall_time_s": self.wall_before + _time.perf_counter() - self.wall0, "restarts": self.restarts,
            "case": self.case.to_dict(), "case_source": self.case.source, "case_base_dir": str(self.case.base_dir),
            "device": str(self.sim.model.device), "warp_version": wp.__version__,
        })
        write_checkpoint(self.out_dir, arrays, meta)
        self.last_ckpt = self.sim.time
        log.info("checkpoint at t = %.6g s in %s", self.sim.time, self.out_dir / CHECKPOINT_NAME)

    def maybe_checkpoint(self) -> None:
        if self.every is not None and self.sim.time >= self.next_ckpt - 1e-12:
            self.next_ckpt = self._following(self.sim.time)
            self.checkpoint()

    # frames
    def write_frame(self) -> None:
        sim = self.sim
        sim.check()
        sim.sample_diagnostics()
        loads = sim.loads()
        values = sim.probes.evaluate(sim.state)
        self.csv.write_loads(sim.time, loads, sim.control.rotation)
        self.csv.write_probes(sim.time, values)
        if self.writers:
            frame = sim.frame(self.k)
            for w in self.writers:
                w.write(frame)
        self.frames += 1
        self.k += 1
        h = self.history
        h["time"].append(sim.time)
        for n in self.names:
            h[n].append(values[n])
        for c, v in zip(("fx", "fy", "fz"), loads.force):
            h[c].append(float(v))
        h["cog_x"].append(float(loads.cog[0]))
        h["cog_y"].append(float(loads.cog[1]))
        self.show(sim.time, self.end, sim.steps)

    def run(self) -> dict:
        # the stop flag covers the clean-up too: a signal then cannot cut a file in half
        with StopFlag() as stop:
            return self._run(stop)

    def _run(self, stop: StopFlag) -> dict:
        sim = self.sim
        status, reason, error = "completed", None, None
        opened = []
        write_json(self.out_dir / "summary.json", self.summary("running", None))
        steps = (self.end - sim.time) / sim.first_dt if sim.first_dt > 0.0 else math.inf
        if steps > LONG_RUN_STEPS:
            log.warning("about %.3g time steps of %.3g s to reach t = %.6g s: this run may take very long (a step "
                        "takes milliseconds or more); check numerics.dt, fluid.viscosity and gravity, or Ctrl-C "
                        "(the run stops with a checkpoint)", steps, sim.first_dt, self.end)
        try:
            info = sim.run_info(self.interval)
            for w in [self.csv, *self.writers]:
                w.open(info)
                opened.append(w)
            while not (self.k > 0 and self._frame_time(self.k - 1) >= self.end - 1e-9):
                t_k = self._frame_time(self.k)
                if sim.time >= t_k - 1e-12:
                    self.write_frame()
                    self.maybe_checkpoint()
                    continue
                sim.advance(t_k, should_stop=stop, on_step=self.maybe_checkpoint)
                if stop():
                    self.checkpoint()
                    status = "interrupted"
                    reason = (f"stopped by {stop.reason} at t = {sim.time:.6g} s; checkpoint "
                              f"{self.out_dir / CHECKPOINT_NAME} (continue with: warp-isph resume {self.out_dir})")
                    break
        except SimulationError as exc:
            status, reason = "failed", str(exc)
            log.info("run failed: %s", exc)
        except KeyboardInterrupt as exc:
            status, reason, error = "interrupted", "interrupted twice: stopped at once, no new checkpoint", exc
        except OSError as exc:          # a full disk, a folder gone: the files written so far stand
            status = "failed"
            reason = f"could not write the run's files in {self.out_dir}: {exc.strerror or exc}"
            error = OutputError(reason)
        except Exception as exc:  # noqa: BLE001 - recorded, then raised again
            status, reason, error = "failed", f"internal error: {type(exc).__name__}: {exc}", exc
        finally:
            for w in opened:
                try:
                    w.close()
                except Exception:  # noqa: BLE001 - a writer failing to close must not hide the run's outcome
                    log.exception("closing %s failed", type(w).__name__)
            self.show(sim.time, self.end, sim.steps, done=True)
        if self.last_ckpt is not None and (status == "failed" or error is not None):
            reason += f" (last checkpoint at t = {self.last_ckpt:.6g} s)"
            if isinstance(error, OutputError):
                error = OutputError(reason)
        summary = self.summary(status, reason)
        if status == "completed":
            from .analysis import free_sloshing_fit

            fit = free_sloshing_fit(self.case.data, self.history)
            if fit is not None:
                summary["sloshing_fit"] = {k: v for k, v in fit.items() if k != "fit"}
        try:
            write_json(self.out_dir / "summary.json", summary)
        except OSError as exc:
            raise OutputError(f"the run {status} ({reason or 'no error'}), but its summary.json could not be "
                              f"written in {self.out_dir}: {exc.strerror or exc}") from None
        if error is None and self.case.data["output"]["report"] and self.frames > 1:
            try:
                from .report import write_report
                summary.update(write_report(self.case, sim, self.history, self.out_dir / "report.png"))
                write_json(self.out_dir / "summary.json", summary)
            except ImportError:
                log.warning("matplotlib is not installed: no report.png (pip install warp-isph[report])")
            except Exception as exc:  # noqa: BLE001 - the run's outputs stand without the plot
                log.warning("report.png failed: %s: %s", type(exc).__name__, exc)
        if error is not None:
            raise error
        return summary

    def summary(self, status: str, reason) -> dict:
        sim = self.sim
        m = sim.model
        st = sim.solver.stats()
        session = _time.perf_counter() - self.wall0
        wall = self.wall_before + session
        out = {
            "status": status,
            "reason": reason,
            "case": sim.case.name,
            "case_source": sim.case.source,
            "dimension": m.dim,
            "fluid_particles": m.n_fluid,
            "wall_particles": m.n_wall,
            "spacing_m": m.spacing,
            "liquid_mass_kg": m.liquid_mass,
            "liquid_mass_unit": "kg/m (per metre of out-of-plane width)" if m.dim == 2 else "kg",
            "steps": sim.steps,
            "frames": self.frames,
            "simulated_time_s": sim.time,
            "wall_time_s": wall,
            "fluid_particle_steps_per_s": m.n_fluid * sim.steps / wall if wall > 0 else None,
            "ppe_preconditioner": sim.solver.cg.preconditioner,
            "ppe_density_tolerance": sim.solver.cg.density_tolerance,
            "ppe_iterations_mean": st["iterations_mean"],
            "ppe_iterations_max": st["iterations_max"],
            "ppe_failures": st["failures"],
            "wall_crossings_safeguarded": st["wall_crossings"],
            "max_density_error": sim.max_density_error,
            "max_volume_change": sim.max_volume_change,
            "device": str(m.device),
            "warp_version": wp.__version__,
            "frame": "tank frame, right-handed, z up, origin at the centre of the tank floor",
            "units": "SI",
        }
        if self.last_ckpt is not None:
            out["checkpoint"] = {"path": str(self.out_dir / CHECKPOINT_NAME), "time_s": self.last_ckpt}
        if self.restarts:
            out["restarts"] = self.restarts
        return out


WALL_TIME_KEYS = ("wall_time_s", "fluid_particle_steps_per_s")
"""summary.json fields that differ between otherwise identical runs."""


def run_case(case: Case, out_dir: Path, device: wp.DeviceLike = None, writers: Sequence[FrameWriter] = (),
             progress: bool | None = None, checkpoint_every: float | None = None) -> dict:
    """Run ``case`` to its end time, writing outputs into ``out_dir``; returns the summary.

    The summary (also ``summary.json``) has ``status`` "completed", "failed"
    (with ``reason``) or "interrupted" (SIGINT/SIGTERM: the run stops at the
    next step boundary and writes a checkpoint). CSV rows are flushed per
    output frame and every writer is closed whatever happens, so what was
    written stays valid. ``checkpoint_every`` [s of simulated time] also
    writes a checkpoint whenever the time passes a multiple of it.
    ``device``: a Warp device (None = Warp's default); ``writers``: further frame
    writers (e.g. USD), opened, written and closed by the loop; ``progress``: a
    progress line on stderr (None = when stderr is a terminal). CaseError for a
    ``checkpoint_every`` that is not a number > 0.
    """
    every = _check_every(checkpoint_every)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with RunLock(out_dir):
        for stale in (out_dir / CHECKPOINT_NAME, out_dir / "checkpoint.json", *[out_dir / n for n in STALE_OUTPUTS]):
            if stale.exists():
                stale.unlink()              # a fresh run: an earlier run's checkpoint, report or animation would
                #                             sit beside outputs they do not belong to (a new one is written anew)
        sim = Simulation(case, device)
        return _Run(sim, out_dir, writers, progress, every).run()


def load_checkpoint_case(out_dir: Path) -> tuple[Case, dict[str, np.ndarray], dict]:
    """The case stored in ``out_dir``'s checkpoint, with the checkpoint itself: (case, arrays,
    metadata); CaseError when the checkpoint is missing or unreadable."""
    arrays, meta = read_checkpoint(out_dir)
    case = Case.from_dict(meta["case"], meta.get("case_source", "<checkpoint>"),
                          Path(meta.get("case_base_dir", ".")))
    return case, arrays, meta


def resume_run(out_dir: Path, device: wp.DeviceLike = None, writers: Sequence[FrameWriter] = (),
               progress: bool | None = None, checkpoint_every: float | None = None) -> dict:
    """Continue the run in ``out_dir`` from its checkpoint; returns the summary.

    The CSVs are cut back to their length at the checkpoint and appended to,
    so they end up as an uninterrupted run's (bit for bit on the same device).
    ``device`` defaults to the checkpoint's; ``checkpoint_every`` to the
    interval the run was started with; ``writers``, ``progress`` as for
    :func:`run_case`. CaseError for a missing, unreadable or mismatched
    checkpoint, or a run that already completed.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise CaseError(f"{out_dir}: no such folder; allowed: the output folder of an interrupted run")
    with RunLock(out_dir):
        return _resume(out_dir, device, writers, progress, checkpoint_every)


def _resume(out_dir: Path, device, writers, progress, checkpoint_every) -> dict:
    if read_summary(out_dir).get("status") == "completed":
        raise CaseError(f"{out_dir}: the run already completed (summary.json); allowed: the output folder "
                        "of an interrupted or failed run")
    case, arrays, meta = load_checkpoint_case(out_dir)
    every = _check_every(checkpoint_every) if checkpoint_every is not None else meta.get("checkpoint_every")
    motion = stored_motion(case, arrays, meta)
    warn_edited_case(case, meta)
    sim = Simulation(case, device if device is not None else meta.get("device"), motion=motion)
    sim.restore(arrays, meta)
    resume = {k: meta.get(k) for k in ("next_frame", "frames", "csv", "csv_crc32", "checkpoint_every",
                                       "next_checkpoint", "wall_time_s", "case_file_sha")}
    resume["restarts"] = int(meta.get("restarts", 0)) + 1
    resume["last_checkpoint"] = meta["time"]
    resume["history"] = arrays["history"]
    cols = history_columns(sim.probes.names)
    if meta.get("history_columns") != cols:
        raise CaseError(f"{out_dir / CHECKPOINT_NAME}: output columns {meta.get('history_columns')} do not match "
                        f"the case's {cols}; allowed: a checkpoint of this case")
    log.info("resuming %s at t = %.6g s (frame %d) with the case and motion stored in the checkpoint",
             case.name, sim.time, resume["next_frame"])
    return _Run(sim, out_dir, writers, progress, every, resume=resume).run()
