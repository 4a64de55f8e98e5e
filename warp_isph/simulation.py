"""A model made ready to step (solver, states, control, probes, motion, guards, snapshots): what the
run loop (:mod:`warp_isph.runner`), the coupling API (:mod:`warp_isph.coupling`) and the FMU step.
Built from a case (``Simulation(case, device)``) or a Python model (:meth:`Simulation.from_model`).

Guards (:meth:`Simulation.check`, one small host read): NaN/inf in particle fields or loads, fluid
outside the tank, a pressure solve at its iteration limit, a neighbour-list overflow; at every step
a time step below the floor (``numerics.dt_min``, default 1e-3 of the first stable step). Each
raises :class:`~warp_isph.errors.SimulationError` with the reason."""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np
import warp as wp

from .config import SolverConfig
from .errors import CaseError, SimulationError
from .output_frames import Frame, RunInfo
from .kernels import health as _hk
from .kernels.types import ROW_UNKNOWN
from .kernels.cg import FAILURES as _CG_FAILURES
from .loads import Loads
from .model import Model
from .probes import PressureProbe, ProbeSet, WaveProbe
from .snapshots import Snapshot, Snapshots  # noqa: F401 (Snapshot re-exported)
from .solver_isph import SolverISPH

if TYPE_CHECKING:
    from .case import Case
    from .motion import MotionSource

log = logging.getLogger(__name__)

DT_FLOOR_FACTOR = 1.0e-3
INITIAL_SOLVE_FRACTION = 1.0     # of the first stable step: the step whose pressure gives the loads at t = 0
START_AT_REST_SPEED = 1.0e-6     # [m/s] wall speed at t = 0 below which the tank counts as starting at rest
_BIG = 1.0e30
_HEALTH_FIELDS = ("particle_x", "particle_v", "particle_rho", "particle_p")


class Simulation(Snapshots):
    """A case made ready to step: model, solver, states, control, probes, motion.

    ``advance(t_end)`` steps exactly to ``t_end`` with even sub-steps no longer
    than the stable (or the case's fixed) time step. ``check()`` raises
    :class:`SimulationError` with the reason when the state is broken;
    ``checkpoint_data()`` / ``restore()`` save and load everything a step
    depends on.
    """

    def __init__(self, case: Case, device: wp.DeviceLike = None, motion: MotionSource | None = None) -> None:
        """``case``: a :class:`warp_isph.case.Case`; device: a Warp device (None = Warp's default);
        motion: a source that replaces the case's ``[motion]`` (a resume's stored table)."""
        self.case = case
        model = case.model(device)
        config = case.solver_config()
        numerics = case.data["numerics"]
        self._build(model, config, lambda solver: case.probes(solver), motion if motion is not None else case.motion(),
                    numerics["dt"], numerics.get("dt_min", 0.0))

    @classmethod
    def from_model(cls, model: Model, config: SolverConfig | None = None, *, wave_probes: Sequence[WaveProbe] = (),
                   pressure_probes: Sequence[PressureProbe] = (), motion: MotionSource | None = None,
                   dt: float = 0.0, dt_min: float = 0.0) -> "Simulation":
        """A simulation of a model built in Python (:class:`warp_isph.ModelBuilder`).

        config: the solver's options (None = defaults); wave_probes, pressure_probes: WaveProbe and PressureProbe
        objects (:mod:`warp_isph.probes`, tank frame); motion: a :class:`~warp_isph.motion.MotionSource` or None
        (at rest, or set from outside); dt: fixed step [s] (0 = the stable one); dt_min: the step floor [s]
        (0 = 1e-3 of the first stable step). ``case`` is None. CaseError for a wrong model, probe or dt.
        """
        if not isinstance(model, Model):
            raise CaseError(f"expected a warp_isph Model (from ModelBuilder), got {type(model).__name__}")
        for p in wave_probes:
            if not isinstance(p, WaveProbe):
                raise CaseError(f"wave_probes: expected WaveProbe objects, got {type(p).__name__}")
        for p in pressure_probes:
            if not isinstance(p, PressureProbe):
                raise CaseError(f"pressure_probes: expected PressureProbe objects, got {type(p).__name__}")
        if not (math.isfinite(dt) and dt >= 0.0) or not (math.isfinite(dt_min) and dt_min >= 0.0):
            raise CaseError(f"dt = {dt!r}, dt_min = {dt_min!r}: allowed: numbers >= 0 [s]")
        self = cls.__new__(cls)
        self.case = None
        self._build(model, config or SolverConfig(), lambda solver: ProbeSet(solver, wave_probes, pressure_probes),
                    motion, float(dt), float(dt_min))
        return self

    def _build(self, model: Model, config: SolverConfig, make_probes, motion, fixed_dt: float,
               dt_min: float) -> None:
        self.model = model
        self.config = config
        self.solver = SolverISPH(self.model, self.config)
        self.probes = make_probes(self.solver)
        self.state = self.model.state()
        self._scratch = self.model.state()
        self.control = self.model.control()
        self.motion = motion
        self.fixed_dt = fixed_dt
        self.time = 0.0
        self.steps = 0
        self.max_density_error = 0.0
        self._volume_probes = self._make_volume_probes()
        self._initial_loads = None
        self._initial_fields = None
        self.volume0 = None
        self.max_volume_change = 0.0
        self.control_time = 0.0
        if self.motion is not None:
            start = self.motion.apply(self.control, 0.0)
            self._warn_moving_start(start)
        self._health = wp.zeros(_hk.SIZE, dtype=wp.int32, device=self.model.device)
        init = np.zeros(_hk.SIZE, dtype=np.int32)
        init[_hk.FIRST_OUT] = np.iinfo(np.int32).max
        self._health_init = wp.array(init, dtype=wp.int32, device=self.model.device)
        self._bounds = self._tank_bounds()
        stable = self.solver.stable_dt(self.state, self.control)
        self.first_dt = self.fixed_dt if self.fixed_dt > 0.0 else stable    # [s], for run-length estimates
        self.dt_floor = 0.0 if self.fixed_dt > 0.0 else (dt_min if dt_min > 0.0 else DT_FLOOR_FACTOR * stable)

    def _warn_moving_start(self, sample) -> None:
        """The liquid starts at rest *in the tank frame*: a tank already moving at t = 0 starts
        it moving with the tank (in the earth frame), not at rest as in an impulsive start."""
        if sample is None:
            return
        speed = float(np.linalg.norm(sample.vel[:3]))
        spin = float(np.linalg.norm(sample.vel[3:]))
        # fastest wall point: translation plus rotation times the tank's half diagonal plus the
        # pivot's distance from the tank centre (the tank-frame origin is the floor centre);
        # under a micrometre per second it is a table's round-off (a spline through samples
        # that start at rest), not a moving start
        lengths = self.model.tank.lengths3()
        centre = np.array([0.0, 0.0, 0.5 * lengths[2]])
        reach = 0.5 * float(np.linalg.norm(lengths)) + float(np.linalg.norm(sample.pivot - centre))
        if speed + spin * reach > START_AT_REST_SPEED:
            log.warning("the tank moves at t = 0 (translation %.3g m/s, rotation %.3g rad/s): the liquid starts "
                        "at rest relative to the tank, i.e. moving with it; for a start from rest in the earth "
                        "frame give the sine a ramp (motion.ramp_periods > 0) or start the table at rest",
                        speed, spin)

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

    def _tank_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box a fluid particle must stay in (half a spacing of slack; an open tank has no lid)."""
        m = self.model
        L = m.tank.lengths3()
        slack = 0.5 * m.spacing
        lo = np.array([-0.5 * L[0], -0.5 * L[1], 0.0]) - slack
        hi = np.array([0.5 * L[0], 0.5 * L[1], L[2]]) + slack
        if not m.tank.closed:
            hi[2] = _BIG
        return lo, hi

    def volume(self) -> float:
        """Liquid volume from the free-surface profile [m^3] (2D: m^2), NaN columns skipped."""
        probes, area = self._volume_probes
        eta = np.array(list(probes.evaluate(self.state).values()))
        eta = eta[np.isfinite(eta)]
        return float(np.sum(self.model.still_water_level + eta) * area)

    def stable_dt(self) -> float:
        """The next step [s]: the fixed one, else the stable one; SimulationError below the floor."""
        if self.fixed_dt > 0.0:
            self.solver.stable_dt(self.state, self.control)     # the solver's time scale for a short step
            return self.fixed_dt
        dt = self.solver.stable_dt(self.state, self.control)
        if not math.isfinite(dt) or dt < self.dt_floor:
            raise SimulationError(f"the time step collapsed to {dt:.3g} s, below the floor {self.dt_floor:.3g} s "
                                  f"(numerics.dt_min), at t = {self.time:.6g} s: the velocities blew up")
        return dt

    def step(self, dt: float) -> None:
        """One step of ``dt`` [s], motion applied at its midpoint; SimulationError for a bad motion."""
        if self.motion is not None:
            self.control_time = self.time + 0.5 * dt
            try:
                self.motion.apply(self.control, self.control_time)
            except ValueError as exc:       # Control.set_motion refuses NaN and non-rotations
                raise SimulationError(f"the tank motion became NaN/inf or invalid at t = {self.control_time:.6g} s "
                                      f"(check the motion input): {exc}") from None
            self._check_control()
        self.solver.step(self.state, self._scratch, self.control, dt)
        self.state, self._scratch = self._scratch, self.state
        self.time += dt
        self.steps += 1

    def loads(self) -> Loads:
        """The loads now (:class:`~warp_isph.loads.Loads`); before the first step those of a pressure
        solve of the initial state (the first stable step, taken and undone bit for bit: its PPE
        with the step's own time scale; a much shorter step weights the density term differently
        and reads 3 % under the weight in still water)."""
        if self.steps:
            return self.solver.loads()
        if self._initial_loads is None:
            snap = self.snapshot()
            self.step(INITIAL_SOLVE_FRACTION * self.first_dt)
            self._initial_loads = self.solver.loads()
            nf = self.model.n_fluid        # the solve's fields, for frame 0's outputs
            self._initial_fields = (self.state.particle_p.numpy()[:nf].copy(),
                                    (self.solver.dirichlet.numpy()[:nf] != ROW_UNKNOWN).astype(np.int32))
            self.restore_snapshot(snap)
        return self._initial_loads

    def _check_control(self) -> None:
        c = self.control
        fm = c.motion
        vals = np.concatenate([np.ravel(c.rotation), np.ravel(c.origin),
                               [float(a) for vec in (fm.accel, fm.omega, fm.omega_dot) for a in vec]])
        if not np.all(np.isfinite(vals)):
            raise SimulationError(f"the tank motion became NaN/inf at t = {self.control_time:.6g} s "
                                  "(check the motion input)")

    def advance(self, t_end: float, should_stop: Callable[[], bool] | None = None,
                on_step: Callable[[], object] | None = None) -> None:
        """Step to exactly ``t_end`` [s] (even sub-steps).

        should_stop(): checked before every step; True returns at once (at a step boundary).
        on_step(): called after every step (the run loop writes checkpoints from it).
        """
        while self.time < t_end - 1e-12:
            if should_stop is not None and should_stop():
                return
            dt = self.stable_dt()
            remaining = t_end - self.time
            n = max(1, math.ceil(remaining / dt - 1e-9))
            self.step(remaining / n)
            if on_step is not None:
                on_step()
        if self.motion is not None:
            self.control_time = self.time
            self.motion.apply(self.control, self.time)

    # -- guards -------------------------------------------------------------
    def health(self) -> dict[str, int]:
        """Counts of what can break a run (one small host read): non-finite values per
        field and in the loads, fluid particles outside the tank, CG failures, neighbour overflow."""
        m, s = self.model, self.solver
        dev = m.device
        lo, hi = self._bounds
        wp.copy(self._health, self._health_init)
        st = self.state
        wp.launch(_hk.state_health, dim=m.n, inputs=[st.particle_x, st.particle_v, st.particle_rho, st.particle_p,
                                                  m.n_fluid, wp.vec3(*lo), wp.vec3(*hi)],
                  outputs=[self._health], device=dev)
        total = s.load_reduce.total
        wp.launch(_hk.solver_health, dim=1, inputs=[total, total.shape[0], s.cg.flags, int(_CG_FAILURES), s.overflow],
                  outputs=[self._health], device=dev)
        h = self._health.numpy()
        return {"particle_x": int(h[_hk.X]), "particle_v": int(h[_hk.V]), "particle_rho": int(h[_hk.RHO]),
                "particle_p": int(h[_hk.P]), "outside": int(h[_hk.OUT]), "first_outside": int(h[_hk.FIRST_OUT]),
                "loads": int(h[_hk.LOADS]), "cg_failures": int(h[_hk.CG]), "neighbour_overflow": int(h[_hk.OVERFLOW])}

    def check(self) -> None:
        """Stop with a clear reason (:class:`SimulationError`) if the state is broken."""
        h = self.health()
        t = f"t = {self.time:.6g} s"
        bad = [f"{name} ({h[name]} particle(s))" for name in _HEALTH_FIELDS if h[name]]
        if bad:
            raise SimulationError(f"NaN/inf values at {t} in {', '.join(bad)}: the run blew up "
                                  "(try a smaller numerics.cfl or numerics.dt, or a finer numerics.spacing)")
        if h["loads"]:
            raise SimulationError(f"the loads became NaN/inf at {t}: the run blew up")
        if h["outside"]:
            i = h["first_outside"]
            x = self.state.particle_x.numpy()[i]
            raise SimulationError(f"{h['outside']} fluid particle(s) left the tank at {t} (particle {i} at "
                                  f"({x[0]:.4g}, {x[1]:.4g}, {x[2]:.4g}) m, tank frame): the run blew up or "
                                  "the liquid spilled")
        if h["cg_failures"]:
            raise SimulationError(f"the pressure solve did not converge within numerics.ppe_max_iterations = "
                                  f"{self.config.ppe_max_iterations} ({h['cg_failures']} solve(s) up to {t}); "
                                  "raise numerics.ppe_max_iterations or numerics.ppe_tolerance")
        if h["neighbour_overflow"]:
            raise SimulationError(f"a particle had {h['neighbour_overflow']} neighbours at {t}, more than the "
                                  f"list's {self.solver.max_nbrs} (particles clumped); raise numerics.max_neighbours")

    # -- read-outs ----------------------------------------------------------
    def sample_diagnostics(self) -> None:
        """Update max_density_error (interior fluid) and max_volume_change from the current state."""
        ratio = self.solver.ratio.numpy()[: self.model.n_fluid]
        interior = self.solver.dirichlet.numpy()[: self.model.n_fluid] == ROW_UNKNOWN
        if self.steps and np.any(interior):
            self.max_density_error = max(self.max_density_error, float(np.max(np.abs(ratio[interior] - 1.0))))
        v = self.volume()
        if self.volume0 is None:
            self.volume0 = v
        elif self.volume0 > 0:
            self.max_volume_change = max(self.max_volume_change, abs(v / self.volume0 - 1.0))

    def frame(self, index: int) -> Frame:
        """The current fluid particles, loads and frame pose as output frame number ``index``."""
        nf = self.model.n_fluid
        s = self.state
        loads = self.loads()          # before the first step: a pressure solve of the initial state ...
        if self.steps == 0:           # ... whose pressure and free surface frame 0 shows
            pressure, surface = self._initial_fields
        else:
            pressure = s.particle_p.numpy()[:nf].copy()
            surface = (self.solver.dirichlet.numpy()[:nf] != ROW_UNKNOWN).astype(np.int32)
        return Frame(index=index, time=self.time, positions=s.particle_x.numpy()[:nf].copy(),
                     velocities=s.particle_v.numpy()[:nf].copy(), pressure=pressure.copy(),
                     density=s.particle_rho.numpy()[:nf].copy(), free_surface=surface.copy(),
                     force=loads.force, moment=loads.moment, rotation=self.control.rotation.copy(),
                     origin=self.control.origin.copy())

    def run_info(self, output_interval: float) -> RunInfo:
        """The run's static description (needs a case) with ``output_interval`` [s]."""
        m = self.model
        return RunInfo(case_name=self.case.name, dim=m.dim, plane=m.tank.plane if m.dim == 2 else "xyz",
                       spacing=m.spacing, n_fluid=m.n_fluid, n_wall=m.n_wall, tank_size=tuple(m.tank.size),
                       reference_point=tuple(m.tank.reference_point), output_interval=output_interval,
                       wall_positions=m.initial_x[m.n_fluid:].copy(),
                       end_time=self.case.data["numerics"]["end_time"],
                       extra={"gravity": float(abs(self.case.data["gravity"])),
                              "still_water_level": float(m.still_water_level)})
