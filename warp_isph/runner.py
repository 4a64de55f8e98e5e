"""The run loop: a :class:`Simulation` built from a case, stepped to output times,
writing CSV (and optional USD) frames, with guards and a summary."""

from __future__ import annotations

import json
import logging
import math
import signal
import sys
import time as _time
from pathlib import Path

import numpy as np
import warp as wp

from .case import Case
from .errors import SimulationError
from .frames import Frame, RunInfo
from .outputs import CsvWriter
from .probes import ProbeSet, WaveProbe
from .solver_isph import SolverISPH

log = logging.getLogger(__name__)


class Simulation:
    """A case made ready to step: model, solver, states, control, probes, motion.

    ``advance(t_end)`` steps exactly to ``t_end`` with even sub-steps no longer
    than the stable (or the case's fixed) time step.
    """

    def __init__(self, case: Case, device=None):
        self.case = case
        self.model = case.model(device)
        self.config = case.solver_config()
        self.solver = SolverISPH(self.model, self.config)
        self.probes = case.probes(self.solver)
        self.state = self.model.state()
        self._scratch = self.model.state()
        self.control = self.model.control()
        self.motion = case.motion()
        self.fixed_dt = case.data["numerics"]["dt"]
        self.time = 0.0
        self.steps = 0
        self.max_density_error = 0.0
        self._volume_probes = self._make_volume_probes()
        self.volume0 = None
        self.max_volume_change = 0.0
        if self.motion is not None:
            self.motion.apply(self.control, 0.0)

    # -- stepping -----------------------------------------------------------
    def _make_volume_probes(self) -> tuple[ProbeSet, float]:
        m = self.model
        sizes = m.tank.size[:-1]
        n_per = [max(4, min(400 if m.dim == 2 else 40, int(L / (2.0 * m.spacing)))) for L in sizes]
        cells = [(np.arange(n) + 0.5) / n * L - 0.5 * L for n, L in zip(n_per, sizes)]
        grids = np.meshgrid(*cells, indexing="ij")
        pts = np.stack([g.ravel() for g in grids], axis=1)
        area = float(np.prod([L / n for n, L in zip(n_per, sizes)]))
        return ProbeSet(self.solver, [WaveProbe(f"v{k}", tuple(p)) for k, p in enumerate(pts)]), area

    def volume(self) -> float:
        """Liquid volume from the free-surface profile [m^3] (2D: m^2), NaN columns skipped."""
        probes, area = self._volume_probes
        eta = np.array(list(probes.evaluate(self.state).values()))
        eta = eta[np.isfinite(eta)]
        return float(np.sum(self.model.still_water_level + eta) * area)

    def stable_dt(self) -> float:
        if self.fixed_dt > 0.0:
            return self.fixed_dt
        dt = self.solver.stable_dt(self.state, self.control)
        if not math.isfinite(dt) or dt < 1e-9:
            raise SimulationError(f"time step collapsed to {dt:.3g} s at t = {self.time:.6g} s "
                                  "(velocities blew up)")
        return dt

    def step(self, dt: float) -> None:
        if self.motion is not None:
            self.motion.apply(self.control, self.time + 0.5 * dt)
        self.solver.step(self.state, self._scratch, self.control, dt)
        self.state, self._scratch = self._scratch, self.state
        self.time += dt
        self.steps += 1

    def advance(self, t_end: float, should_stop=None) -> None:
        """Step to exactly ``t_end`` [s] (even sub-steps)."""
        while self.time < t_end - 1e-12:
            if should_stop is not None and should_stop():
                return
            dt = self.stable_dt()
            remaining = t_end - self.time
            n = max(1, math.ceil(remaining / dt - 1e-9))
            self.step(remaining / n)
        if self.motion is not None:
            self.motion.apply(self.control, self.time)

    # -- read-outs ----------------------------------------------------------
    def check(self) -> None:
        """Stop with a clear reason if the state is broken (host sync)."""
        loads = self.solver.loads()
        if not (np.all(np.isfinite(loads.force)) and np.all(np.isfinite(loads.moment))):
            raise SimulationError(f"loads became NaN/inf at t = {self.time:.6g} s")
        x = self.state.particle_x.numpy()[: self.model.n_fluid]
        if not np.all(np.isfinite(x)):
            raise SimulationError(f"particle positions became NaN/inf at t = {self.time:.6g} s")
        L = self.model.tank.lengths3()
        lo = np.array([-0.5 * L[0], -0.5 * L[1], 0.0]) - 0.5 * self.model.spacing
        hi = np.array([0.5 * L[0], 0.5 * L[1], L[2]]) + 0.5 * self.model.spacing
        out = np.any((x < lo) | (x > hi), axis=1)
        if self.model.dim == 2:
            out = np.any((x[:, [0, 2]] < lo[[0, 2]]) | (x[:, [0, 2]] > hi[[0, 2]]), axis=1) \
                if self.model.tank.plane == "xz" else np.any((x[:, 1:] < lo[1:]) | (x[:, 1:] > hi[1:]), axis=1)
        if np.any(out):
            raise SimulationError(f"{int(out.sum())} fluid particle(s) left the tank at t = {self.time:.6g} s")
        st = self.solver.stats()
        if st["failures"]:
            raise SimulationError(f"the pressure solve did not converge within numerics.ppe_max_iterations = "
                                  f"{self.config.ppe_max_iterations} at t = {self.time:.6g} s")
        if st["neighbour_overflow"]:
            raise SimulationError(f"a particle had {st['neighbour_overflow']} neighbours, more than the list's "
                                  f"{self.solver.max_nbrs} (particles clumped); raise numerics.max_neighbours")

    def sample_diagnostics(self) -> None:
        ratio = self.solver.ratio.numpy()[: self.model.n_fluid]
        interior = self.solver.dirichlet.numpy()[: self.model.n_fluid] == 0
        if self.steps and np.any(interior):
            self.max_density_error = max(self.max_density_error, float(np.max(np.abs(ratio[interior] - 1.0))))
        v = self.volume()
        if self.volume0 is None:
            self.volume0 = v
        elif self.volume0 > 0:
            self.max_volume_change = max(self.max_volume_change, abs(v / self.volume0 - 1.0))

    def frame(self, index: int) -> Frame:
        nf = self.model.n_fluid
        s = self.state
        loads = self.solver.loads()
        return Frame(index=index, time=self.time, positions=s.particle_x.numpy()[:nf].copy(),
                     velocities=s.particle_v.numpy()[:nf].copy(), pressure=s.particle_p.numpy()[:nf].copy(),
                     density=s.particle_rho.numpy()[:nf].copy(),
                     free_surface=(self.solver.dirichlet.numpy()[:nf] != 0).astype(np.int32),
                     force=loads.force, moment=loads.moment, rotation=self.control.rotation.copy(),
                     origin=self.control.origin.copy())

    def run_info(self, output_interval: float) -> RunInfo:
        m = self.model
        return RunInfo(case_name=self.case.name, dim=m.dim, plane=m.tank.plane if m.dim == 2 else "xyz",
                       spacing=m.spacing, n_fluid=m.n_fluid, n_wall=m.n_wall, tank_size=tuple(m.tank.size),
                       reference_point=tuple(m.tank.reference_point), output_interval=output_interval,
                       wall_positions=m.initial_x[m.n_fluid:].copy(),
                       end_time=self.case.data["numerics"]["end_time"])


class _StopFlag:
    """SIGINT / SIGTERM stop the run at the next step boundary."""

    def __init__(self):
        self.reason = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:      # not the main thread
                pass
        return self

    def _handler(self, signum, _frame):
        self.reason = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False

    def __call__(self) -> bool:
        return self.reason is not None


def _progress(enabled: bool):
    if not enabled:
        return lambda *a, **k: None
    last = [0.0]

    def show(t, end, steps, done=False):
        now = _time.monotonic()
        if not done and now - last[0] < 0.25:
            return
        last[0] = now
        frac = min(1.0, t / end) if end > 0 else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f} %  t = {t:.4f} / {end:g} s  steps {steps}")
        if done:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def run_case(case: Case, out_dir: Path, device=None, writers=(), progress: bool | None = None) -> dict:
    """Run ``case`` to its end time, writing outputs into ``out_dir``; returns the summary.

    The summary (also ``summary.json``) has ``status`` "completed", "failed"
    (with ``reason``) or "interrupted". CSV rows are flushed per output frame
    and every writer is closed whatever happens, so what was written stays valid.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    wall0 = _time.perf_counter()
    sim = Simulation(case, device)
    interval = case.data["output"]["interval"]
    end = case.data["numerics"]["end_time"]
    names = sim.probes.names
    units = {p.name: "m" for p in sim.probes.waves} | {p.name: "Pa" for p in sim.probes.pressures}
    csv_writer = CsvWriter(out_dir, names, units)
    all_writers = [csv_writer, *writers]
    info = sim.run_info(interval)
    status, reason = "completed", None
    show = _progress(sys.stderr.isatty() if progress is None else progress)
    frames = 0
    history = {"time": [], **{n: [] for n in names}, "fx": [], "fy": [], "fz": []}
    try:
        for w in all_writers:
            w.open(info)
        with _StopFlag() as stop:
            k = 0
            while True:
                sim.check()
                sim.sample_diagnostics()
                loads = sim.solver.loads()
                values = sim.probes.evaluate(sim.state)
                csv_writer.write_loads(sim.time, loads, sim.control.rotation)
                csv_writer.write_probes(sim.time, values)
                frame = sim.frame(k)
                for w in writers:
                    w.write(frame)
                frames += 1
                history["time"].append(sim.time)
                for n in names:
                    history[n].append(values[n])
                for c, v in zip(("fx", "fy", "fz"), loads.force):
                    history[c].append(float(v))
                show(sim.time, end, sim.steps)
                if sim.time >= end - 1e-9:
                    break
                k += 1
                sim.advance(min(end, k * interval), should_stop=stop)
                if stop():
                    status, reason = "interrupted", f"stopped by {stop.reason} at t = {sim.time:.6g} s"
                    break
    except SimulationError as exc:
        status, reason = "failed", str(exc)
        log.error("run failed: %s", exc)
    finally:
        for w in all_writers:
            try:
                w.close()
            except Exception:  # noqa: BLE001 - a writer failing to close must not hide the run's outcome
                log.exception("closing %s failed", type(w).__name__)
        show(sim.time, end, sim.steps, done=True)
    wall = _time.perf_counter() - wall0
    summary = _summary(sim, status, reason, wall, frames)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    if case.data["output"]["report"] and frames > 1:
        try:
            from .report import write_report
            summary.update(write_report(case, sim, history, out_dir / "report.png"))
            (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        except ImportError:
            log.warning("matplotlib is not installed: no report.png (pip install warp-isph[report])")
    return summary


def _summary(sim: Simulation, status: str, reason, wall: float, frames: int) -> dict:
    m = sim.model
    st = sim.solver.stats()
    return {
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
        "frames": frames,
        "simulated_time_s": sim.time,
        "wall_time_s": wall,
        "fluid_particle_steps_per_s": m.n_fluid * sim.steps / wall if wall > 0 else None,
        "ppe_iterations_mean": st["iterations_mean"],
        "ppe_iterations_max": st["iterations_max"],
        "max_density_error": sim.max_density_error,
        "max_volume_change": sim.max_volume_change,
        "device": str(m.device),
        "warp_version": wp.__version__,
        "frame": "tank frame, right-handed, z up, origin at the centre of the tank floor",
        "units": "SI",
    }
