"""A tank coupled to a ship-motion model in Python: one call per ship step, loads where the ship wants them.

::

    tank = CoupledTank(model)                      # a Model, a Case, or a case name / TOML path
    tank.set_motion(pose, vel, acc)                # the ship's motion now, earth axes, about the pivot
    for k in range(n):
        snap = tank.snapshot(snap)                 # the start of the ship step (reuses snap's buffers)
        out = tank.advance(h, pose1, vel1, acc1)   # the motion at t + h; sub-stepped exactly to t + h
        ...                                        # out.mean.moment_earth, out.end.force, ...
        tank.restore(snap)                         # a corrector step starts again from the same state

Motion: pose = (surge, sway, heave [m], roll, pitch, yaw [rad]) of the pivot in
earth axes (z up, z-y-x angles; :mod:`warp_isph.motion`), vel and acc their
time derivatives (earth-fixed rates, Fossen's eta_dot and eta_ddot). Within a
ship step the motion is the quintic matching pose, velocity and acceleration
at both ends (:func:`warp_isph.kinematics.quintic_hermite`); ``advance(h)``
without an end motion holds the current one (a co-simulation master's held
inputs). The origin acceleration and angular rates the solver needs are
computed here (:func:`warp_isph.kinematics.frame_kinematics`).

Loads (:class:`TankLoads`): the force [N] and moment [N m] of the liquid on
the tank (2D: per metre of width), about a point fixed in the tank (tank
frame; default the pivot), in tank axes and in earth axes. :class:`StepLoads`
gives them at the end of the ship step and as the step mean (each sub-step's
loads weighted by its length; earth axes with that sub-step's rotation).

Several tanks in one process: one :class:`CoupledTank` each (same or
different devices); they share the compiled kernels and nothing else.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .errors import CaseError, SimulationError
from .kinematics import moment_about, quintic_hermite, vec6
from .model import Model
from .motion import IN_PLANE, MotionSample, MotionSource, in_plane
from .simulation import Simulation, Snapshot

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from pathlib import Path

    import warp as wp

    from .case import Case
    from .config import SolverConfig
    from .probes import PressureProbe, WaveProbe


LONG_STEP_SUBSTEPS = 2000     # a ship step needing more SPH steps than this is warned about (a slow call)


class ShipStepMotion(MotionSource):
    """The tank's motion over the current ship step (a :class:`~warp_isph.motion.MotionSource`).

    ``pose``, ``vel``, ``acc``: the motion at the start of the step (six dof, SI); ``end``:
    (pose, vel, acc) at ``t0 + h``, or None to hold the start motion. ``pivot``: the centre of
    rotation [m], tank frame (3 values; ValueError otherwise).
    """

    def __init__(self, pivot: Sequence[float] | np.ndarray) -> None:
        self.pivot = np.asarray(pivot, dtype=np.float64).reshape(3)
        self.pose, self.vel, self.acc = np.zeros(6), np.zeros(6), np.zeros(6)
        self.end: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.t0 = 0.0
        self.h = 0.0

    def sample(self, t: float) -> MotionSample:
        """The motion at time ``t`` [s] (clamped to the current step)."""
        if self.end is None:
            return MotionSample(t, self.pose, self.vel, self.acc, self.pivot)
        s = min(max(t - self.t0, 0.0), self.h)
        pose, vel, acc = quintic_hermite((self.pose, self.vel, self.acc), self.end, self.h, s)
        return MotionSample(t, pose, vel, acc, self.pivot)


@dataclass(frozen=True, eq=False)
class TankLoads:
    """Force [N] and moment [N m] (2D: per metre) of the liquid on the tank, the moment about
    ``point`` (tank frame [m]): in tank axes (``force``, ``moment``) and earth axes
    (``force_earth``, ``moment_earth``; z up)."""

    force: np.ndarray
    moment: np.ndarray
    force_earth: np.ndarray
    moment_earth: np.ndarray
    point: np.ndarray


@dataclass(frozen=True, eq=False)
class StepLoads:
    """What :meth:`CoupledTank.advance` returns.

    time: the end of the ship step [s]; h: its length [s]; substeps: SPH steps taken;
    end: :class:`TankLoads` at ``time``; mean: their mean over the step; cog: the
    liquid's centre of gravity at ``time`` [m], tank frame.
    """

    time: float
    h: float
    substeps: int
    end: TankLoads
    mean: TankLoads
    cog: np.ndarray


@dataclass(eq=False)
class TankSnapshot:
    """A :meth:`CoupledTank.snapshot`: the simulation's, the current motion, the last loads."""

    sim: Snapshot
    motion: tuple[np.ndarray, np.ndarray, np.ndarray]
    last: StepLoads | None
    failed: str | None


class CoupledTank:
    """One tank stepped by ship steps.

    source: a :class:`~warp_isph.model.Model` (from :class:`~warp_isph.ModelBuilder`), a
    :class:`~warp_isph.case.Case`, or a built-in case name or TOML path (``overrides``:
    ``table.key=value`` strings for those); config: solver options for a Model (a case
    carries its own); pivot: the centre of rotation [m], tank frame (None = the tank's
    reference point); about: the default point the moments are taken about [m], tank frame
    (None = the pivot); device: Warp device (None = the default) for a case;
    wave_probes / pressure_probes: probes of a Model (a case carries its own).
    Errors: :class:`~warp_isph.errors.CaseError` for bad arguments, ValueError for bad
    motion or step input, :class:`~warp_isph.errors.SimulationError` for a step the solver
    cannot finish (then :meth:`advance` refuses until :meth:`restore`).
    """

    def __init__(self, source: Model | Case | str | Path, *, config: SolverConfig | None = None,
                 pivot: Sequence[float] | None = None, about: Sequence[float] | None = None,
                 device: wp.DeviceLike = None, overrides: Sequence[str] = (),
                 wave_probes: Sequence[WaveProbe] = (), pressure_probes: Sequence[PressureProbe] = ()) -> None:
        if isinstance(source, Model):
            self.sim = Simulation.from_model(source, config, wave_probes=wave_probes,
                                             pressure_probes=pressure_probes)
            self.name = f"model of {source.n_fluid} fluid particles"
        else:
            if config is not None or wave_probes or pressure_probes:
                raise CaseError("config and probes belong to a Model; a case carries its own ([numerics], [output])")
            from .case import Case
            case = source if isinstance(source, Case) else Case.load(str(source), list(overrides))
            self.sim = Simulation(case, device)
            self.name = case.name
        self.model = self.sim.model
        self.pivot = _point(self.model.tank.reference_point if pivot is None else pivot, "pivot")
        self.about = self.pivot if about is None else _point(about, "about")
        self.motion = ShipStepMotion(self.pivot)
        self.sim.motion = self.motion
        self.motion.apply(self.sim.control, self.sim.time)
        self.failed: str | None = None
        self.last: StepLoads | None = None

    @property
    def time(self) -> float:
        """The tank's time [s] (0 at the start)."""
        return self.sim.time

    def set_motion(self, pose: Sequence[float] | None = None, vel: Sequence[float] | None = None,
                   acc: Sequence[float] | None = None) -> None:
        """The motion now: pose [m, rad], velocity and acceleration (earth axes, about the pivot;
        None = 0; six values each). ValueError for non-finite values, wrong lengths or, in 2D, a
        dof out of the tank's plane (nothing changed)."""
        values = self._motion(pose, vel, acc)
        old = (self.motion.pose, self.motion.vel, self.motion.acc)
        self.motion.pose, self.motion.vel, self.motion.acc = values
        try:
            self.motion.apply(self.sim.control, self.sim.time)
        except ValueError:
            self.motion.pose, self.motion.vel, self.motion.acc = old
            raise

    def _motion(self, pose, vel, acc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        values = tuple(_motion6(v, name) for v, name in ((pose, "pose"), (vel, "vel"), (acc, "acc")))
        if self.model.dim == 2:
            plane = self.model.tank.plane
            bad = in_plane(np.stack(values), plane)[1]
            if bad:
                raise ValueError(f"a 2D {plane} tank moves in {', '.join(IN_PLANE[plane])} only; "
                                 f"not in {', '.join(bad)}")
        return values

    def advance(self, h: float, pose: Sequence[float] | None = None, vel: Sequence[float] | None = None,
                acc: Sequence[float] | None = None, *, about: Sequence[float] | None = None) -> StepLoads:
        """Advance exactly by ``h`` [s] (even sub-steps no longer than the stable step).

        pose, vel, acc: the motion at the end of the step (as :meth:`set_motion`); all None:
        the current motion is held. about: the moments' point [m], tank frame (None = the
        tank's default). Returns the end-of-step and step-mean loads (:class:`StepLoads`).
        ValueError for h <= 0 or bad motion input, CaseError for a bad ``about``,
        SimulationError if the step fails or an earlier one did (until :meth:`restore`).
        """
        if self.failed is not None:
            raise SimulationError(f"a previous step failed ({self.failed}); restore a snapshot first")
        h = float(h)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"ship step h = {h!r}: allowed: a number > 0 [s]")
        point = self.about if about is None else _point(about, "about")
        mo = self.motion
        if pose is None and vel is None and acc is None:
            mo.end = None
        else:
            mo.end = self._motion(pose, vel, acc)
        mo.t0, mo.h = self.sim.time, h
        stable = self.sim.state.stable_dt or self.sim.first_dt
        if stable > 0.0 and h / stable > LONG_STEP_SUBSTEPS:
            log.warning("a ship step of %.4g s takes about %.3g SPH steps (stable step %.3g s): the call will take "
                        "a while; communication steps of up to %.3g s keep it under %d SPH steps", h, h / stable,
                        stable, LONG_STEP_SUBSTEPS * stable, LONG_STEP_SUBSTEPS)
        sums = np.zeros((4, 3))
        counts = [0, 0.0]
        sim = self.sim

        def accumulate() -> None:
            dt = sim.state.last_dt
            loads = _tank_loads(sim, point)
            sums[:] += dt * np.stack([loads.force, loads.moment, loads.force_earth, loads.moment_earth])
            counts[0] += 1
            counts[1] += dt

        try:
            sim.advance(mo.t0 + h, on_step=accumulate)
            sim.check()
        except (SimulationError, ValueError) as exc:
            self.failed = str(exc)
            raise SimulationError(str(exc)) from None
        finally:
            if mo.end is not None:
                mo.pose, mo.vel, mo.acc = mo.end
            mo.end = None
        mean = sums / counts[1] if counts[1] > 0 else sums
        end = _tank_loads(sim, point)
        self.last = StepLoads(time=sim.time, h=h, substeps=counts[0], end=end,
                              mean=TankLoads(*mean, point=point), cog=sim.solver.loads().cog)
        return self.last

    def loads(self, about: Sequence[float] | None = None) -> TankLoads:
        """The loads now [N, N m] about ``about`` (tank frame [m]; None = the default point); before
        the first step those of a pressure solve of the initial state (:meth:`Simulation.loads`).
        CaseError unless ``about`` is 3 finite numbers."""
        point = self.about if about is None else _point(about, "about")
        return _tank_loads(self.sim, point)

    def probes(self) -> dict[str, float]:
        """The probes now: wave elevations [m] and pressures [Pa] by name."""
        return self.sim.probes.evaluate(self.sim.state)

    def snapshot(self, into: TankSnapshot | None = None) -> TankSnapshot:
        """Everything the next steps depend on (device copies; ``into``: reuse its buffers)."""
        sim = self.sim.snapshot(into.sim if into is not None else None)
        mo = self.motion
        return TankSnapshot(sim=sim, motion=(mo.pose.copy(), mo.vel.copy(), mo.acc.copy()), last=self.last,
                            failed=self.failed)

    def restore(self, snap: TankSnapshot) -> None:
        """Go back (or forward) to a :meth:`snapshot` of this tank: the next :meth:`advance` steps
        on bit for bit. ValueError for another tank's snapshot."""
        if not isinstance(snap, TankSnapshot):
            raise ValueError(f"expected a TankSnapshot, got {type(snap).__name__}")
        self.sim.restore_snapshot(snap.sim)
        self.motion.pose, self.motion.vel, self.motion.acc = (v.copy() for v in snap.motion)
        self.motion.end = None
        self.last = snap.last
        self.failed = snap.failed


def _tank_loads(sim: Simulation, point: np.ndarray) -> TankLoads:
    loads = sim.loads()
    force = loads.force
    moment = moment_about(loads.moment, force, sim.model.tank.reference_point, point)
    rot = sim.control.rotation
    return TankLoads(force, moment, rot @ force, rot @ moment, point)


def _point(value, name: str, expected: str = "must be [x, y, z] in metres, tank frame") -> np.ndarray:
    """``value`` as a point [x, y, z] [m] (float64); CaseError "<name> <expected> (got <value>)"
    unless it is three finite numbers."""
    try:
        p = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise CaseError(f"{name} {expected} (got {value!r})")
    return p


def _motion6(values, name: str) -> np.ndarray:
    try:
        v = vec6(values, name)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {v.tolist()}: values must be finite")
    return v
