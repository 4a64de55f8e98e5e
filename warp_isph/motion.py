"""Prescribed rigid motion of the tank: pose, velocity and acceleration in, frame motion out.

Frames (all right-handed, SI units, angles in radians)
------------------------------------------------------

=============  =================================================================
frame          definition
=============  =================================================================
tank           fixed to the tank: origin at the centre of the tank floor, z up
               along the walls; the solver works in this frame
               (:mod:`warp_isph.model`). If the tank's x axis points to the bow,
               y points to port.
earth          inertial; coincides with the tank frame when the tank is at rest
               (pose = 0), so its z is up and its x, y are the tank's rest axes.
SNAME (body)   x forward, y starboard, z down (SNAME 1950, Fossen): the tank
               frame turned 180 deg about x, i.e. y and z flipped. SNAME
               earth axes ("NED-like") are the earth frame turned the same way.
=============  =================================================================

The pose has six degrees of freedom, in this order (:data:`DOFS`):

=======  ======  ==============================================================
dof      unit    meaning
=======  ======  ==============================================================
surge    m       translation along the earth (rest) x axis
sway     m       translation along the earth (rest) y axis
heave    m       translation along the earth (rest) z axis (up)
roll     rad     rotation phi about x   \\
pitch    rad     rotation theta about y  } applied yaw-pitch-roll (z-y-x, SNAME):
yaw      rad     rotation psi about z   /  R = Rz(psi) Ry(theta) Rx(phi)
=======  ======  ==============================================================

``R`` maps tank axes to earth axes (``v_earth = R v_tank``). The rotation is
about the *pivot* ``p``, a point fixed in the tank and given in the tank frame;
the translations move the pivot: a tank point ``r`` (tank frame) is at

    X(r) = T + p + R (r - p)         (earth frame, T = (surge, sway, heave)),

so the earth position of the tank-frame origin is ``O = T + p - R p``.

What the solver needs (tank axes), derived analytically from the pose and its
first and second time derivatives (no finite differences):

* angular velocity ``omega = E(phi, theta) d(phi, theta, psi)/dt`` with the
  kinematic matrix of the z-y-x angles (the inverse of Fossen's T(Theta))::

      E = [[1,        0,            -sin(theta)],
           [0,  cos(phi),  cos(theta) sin(phi)],
           [0, -sin(phi),  cos(theta) cos(phi)]]

  which satisfies ``R^T dR/dt = [omega]x``;
* angular acceleration ``omega_dot = E eta_ddot + (dE/dt) eta_dot``;
* acceleration of the tank-frame origin
  ``a_O = R^T T_ddot - omega_dot x p - omega x (omega x p)``
  (the pivot's acceleration is ``R^T T_ddot``).

:meth:`MotionSource.apply` hands these to :meth:`warp_isph.Control.set_motion`;
the solver then adds the non-inertial body force
``g_tank - a_O - omega_dot x r - omega x (omega x r) - 2 omega x u``
(:func:`warp_isph.kernels.types.body_force`).

Sources: :class:`SineMotion`, :class:`TableMotion` (CSV), :class:`StreamedMotion`
(set from Python before each step, e.g. by the FMI adapter) and
:class:`UniformAccelerationMotion` (a translation whose acceleration is ramped
in and then held: the tilted-free-surface check). :func:`motion_from_config`
reads a case file's ``[motion]`` table.

Loads in other points and axes: :mod:`warp_isph.kinematics` (re-exported here).

2D tanks: an x-z tank can only take surge, heave and pitch; a y-z tank sway,
heave and roll (:meth:`MotionSource.check_tank`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from .errors import CaseError
from .kinematics import (DOFS, EarthLoads, euler_rate_matrix, euler_rate_matrix_dot, frame_kinematics,  # noqa: F401
                         loads_to_earth, loads_to_sname, moment_about, pose_to_sname, rotation_matrix, skew,
                         to_sname)
from .kinematics import vec6 as _vec6

if TYPE_CHECKING:
    from .model import Control, Tank

log = logging.getLogger(__name__)


MOTION_KINDS: tuple[str, ...] = ("none", "sine", "table")
SINE_KEYS: tuple[str, ...] = ("kind", "dof", "amplitude", "period", "phase", "ramp_periods", "pivot")
TABLE_KEYS: tuple[str, ...] = ("kind", "file", "pivot")

IN_PLANE = {"xz": ("surge", "heave", "pitch"), "yz": ("sway", "heave", "roll")}
"""The dof a 2D tank can move in, by plane."""


def in_plane(values, plane: str) -> tuple[np.ndarray, list[str]]:
    """``values`` (six dof, or rows of six) with the dof a 2D ``plane`` tank cannot move in set to 0,
    and the names of those that were not 0."""
    v = np.array(values, dtype=np.float64, copy=True)
    dropped = []
    for k, d in enumerate(DOFS):
        if d not in IN_PLANE[plane]:
            if np.any(v[..., k] != 0.0):
                dropped.append(d)
            v[..., k] = 0.0
    return v, dropped


@dataclass(frozen=True, eq=False)
class MotionSample:
    """The tank's motion at one instant.

    Given: ``time`` [s]; ``pose``, ``vel``, ``acc``: the six dof of
    :data:`DOFS` (m, rad) and their first and second time derivatives;
    ``pivot`` [m], tank frame.

    Derived (on construction):
        rotation: R, tank-to-earth (3x3);
        origin: earth position of the tank-frame origin [m];
        origin_velocity: its velocity, earth axes [m/s];
        accel: acceleration of the tank-frame origin, *tank axes* [m/s^2];
        omega: angular velocity, tank axes [rad/s];
        omega_dot: angular acceleration, tank axes [rad/s^2].
    """

    time: float
    pose: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    pivot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(init=False)
    origin: np.ndarray = field(init=False)
    origin_velocity: np.ndarray = field(init=False)
    accel: np.ndarray = field(init=False)
    omega: np.ndarray = field(init=False)
    omega_dot: np.ndarray = field(init=False)

    def __post_init__(self):
        pose, vel, acc = _vec6(self.pose, "pose"), _vec6(self.vel, "vel"), _vec6(self.acc, "acc")
        p = np.asarray(self.pivot, dtype=np.float64).reshape(3)
        k = frame_kinematics(pose, vel, acc, p)
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen dataclass)
        put("time", float(self.time))
        put("pose", pose)
        put("vel", vel)
        put("acc", acc)
        put("pivot", p)
        for name, value in zip(k._fields, k):
            put(name, value)

    def point_to_earth(self, r_tank: Sequence[float] | np.ndarray) -> np.ndarray:
        """Earth position [m] of a tank-frame point [m] ((3,) in, (3,) out; or (n, 3) in, (n, 3) out)."""
        r = np.asarray(r_tank, dtype=np.float64)
        return self.origin + r @ self.rotation.T

    def apply(self, control: Control) -> None:
        """Set ``control`` (a :class:`warp_isph.Control`) to this motion; ValueError if it refuses it."""
        control.set_motion(rotation=self.rotation, origin=self.origin, accel=tuple(self.accel),
                           omega=tuple(self.omega), omega_dot=tuple(self.omega_dot))


# ---------------------------------------------------------------------------
# sources
# ---------------------------------------------------------------------------
class MotionSource:
    """Base of the motion sources: ``sample(t)`` and ``apply(control, t)``."""

    pivot: np.ndarray

    def sample(self, t: float) -> MotionSample:  # pragma: no cover - abstract
        """The motion at time ``t`` [s]; subclasses implement it (NotImplementedError here)."""
        raise NotImplementedError

    def apply(self, control: Control, t: float) -> MotionSample:
        """Set ``control`` to the motion at time ``t`` [s]; returns the sample (ValueError if the
        control refuses it: non-finite values)."""
        s = self.sample(t)
        s.apply(control)
        return s

    def active_dofs(self) -> tuple[str, ...]:
        """Degrees of freedom this source can move (all six where unknown)."""
        return DOFS

    def check_tank(self, tank: Tank) -> None:
        """CaseError if a 2D tank is asked to move out of its plane."""
        if tank.dim != 2:
            return
        allowed = IN_PLANE[tank.plane]
        bad = [d for d in self.active_dofs() if d not in allowed]
        if bad:
            raise CaseError(f"motion: a 2D {tank.plane} tank can move in {', '.join(allowed)} only; "
                            f"not in {', '.join(bad)}; allowed: {', '.join(allowed)}")


def smooth_ramp(u: float) -> tuple[float, float, float]:
    """C2 ramp s(u) = 10u^3 - 15u^4 + 6u^5 on [0, 1] (0 before, 1 after) and ds/du, d2s/du2.

    Its first and second derivatives vanish at both ends, so a ramped sine has
    continuous displacement, velocity and acceleration.
    """
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return (u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) ** 2, 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


def _broadcast(value, n: int, name: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.shape != (n,):
        raise CaseError(f"motion.{name}: needs 1 or {n} values (one per dof), got {a.size}")
    return a


class SineMotion(MotionSource):
    """Harmonic motion of one or more dof: q_k(t) = A_k s(t / (n_r T_k)) sin(2 pi t / T_k + phase_k).

    dof: a name of :data:`DOFS` or a list of them; amplitude [m or rad],
    period [s] and phase [rad] are scalars or one value per dof; the ramp
    s (:func:`smooth_ramp`, C2) lasts ``ramp_periods`` of each dof's own
    period (0: no ramp); its derivatives are included in vel and acc.
    pivot: centre of rotation, tank frame [m]. CaseError for an unknown or repeated dof, a
    period <= 0, non-finite amplitude or phase, ramp_periods < 0, a wrong number of values or a
    pivot that is not 3 finite numbers.
    """

    def __init__(self, dof: str | Sequence[str], amplitude: float | Sequence[float],
                 period: float | Sequence[float], phase: float | Sequence[float] = 0.0,
                 ramp_periods: float = 0.0, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        names = [dof] if isinstance(dof, str) else list(dof)
        if not names:
            raise CaseError("motion.dof: give at least one degree of freedom")
        for d in names:
            if d not in DOFS:
                raise CaseError(f"motion.dof: {d!r} is not a degree of freedom; allowed: {', '.join(DOFS)}")
        if len(set(names)) != len(names):
            raise CaseError(f"motion.dof: a degree of freedom is listed twice: {names}")
        n = len(names)
        self.dofs = tuple(names)
        self.index = np.array([DOFS.index(d) for d in names])
        self.amplitude = _broadcast(amplitude, n, "amplitude")
        self.period = _broadcast(period, n, "period")
        self.phase = _broadcast(phase, n, "phase")
        if np.any(self.period <= 0.0) or not np.all(np.isfinite(self.period)):
            raise CaseError(f"motion.period: must be > 0 s (got {self.period.tolist()})")
        if not np.all(np.isfinite(self.amplitude)) or not np.all(np.isfinite(self.phase)):
            raise CaseError("motion: motion.amplitude and motion.phase must be finite numbers")
        self.ramp_periods = float(ramp_periods)
        if not (self.ramp_periods >= 0.0 and math.isfinite(self.ramp_periods)):
            raise CaseError(f"motion.ramp_periods: must be >= 0 (got {ramp_periods})")
        self.pivot = _pivot(pivot)

    def active_dofs(self) -> tuple[str, ...]:
        """The dof given with a non-zero amplitude."""
        return tuple(d for d, a in zip(self.dofs, self.amplitude) if a != 0.0)

    def sample(self, t: float) -> MotionSample:
        """The ramped sine's pose, velocity and acceleration at time ``t`` [s]."""
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        for k, idx in enumerate(self.index):
            a, T, ph = self.amplitude[k], self.period[k], self.phase[k]
            w = 2.0 * math.pi / T
            sn, cs = math.sin(w * t + ph), math.cos(w * t + ph)
            if self.ramp_periods > 0.0:
                tr = self.ramp_periods * T
                r, r1, r2 = smooth_ramp(t / tr)
                r1, r2 = r1 / tr, r2 / tr**2
            else:
                r, r1, r2 = 1.0, 0.0, 0.0
            pose[idx] = a * r * sn
            vel[idx] = a * (r1 * sn + r * w * cs)
            acc[idx] = a * (r2 * sn + 2.0 * r1 * w * cs - r * w * w * sn)
        return MotionSample(t, pose, vel, acc, self.pivot)


class UniformAccelerationMotion(MotionSource):
    """Translation at a constant acceleration, ramped in: a(t) = a s(t / ramp_time), plus a
    constant initial velocity.

    acceleration: (surge, sway, heave) accelerations [m/s^2] reached at
    ``ramp_time`` [s] (C2 ramp :func:`smooth_ramp`; 0 = a step) and then held;
    velocity: (surge, sway, heave) velocity at t = 0 [m/s]. With zero
    acceleration this is the constant-velocity motion of the Galilean check.
    Displacement and velocity are the exact integrals. pivot: centre of rotation, tank
    frame [m]. CaseError for ramp_time < 0 or NaN or a bad pivot; ValueError unless
    acceleration and velocity have 3 entries.
    """

    def __init__(self, acceleration: Sequence[float] = (0.0, 0.0, 0.0), ramp_time: float = 0.0,
                 velocity: Sequence[float] = (0.0, 0.0, 0.0), pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.acceleration = np.asarray(acceleration, dtype=np.float64).reshape(3)
        self.velocity = np.asarray(velocity, dtype=np.float64).reshape(3)
        self.ramp_time = float(ramp_time)
        if not self.ramp_time >= 0.0:
            raise CaseError(f"ramp_time must be >= 0 s (got {ramp_time})")
        self.pivot = _pivot(pivot)

    def active_dofs(self) -> tuple[str, ...]:
        """The translations with a non-zero acceleration or initial velocity."""
        moving = (self.acceleration != 0.0) | (self.velocity != 0.0)
        return tuple(d for d, m in zip(DOFS[:3], moving) if m)

    def _profile(self, t: float) -> tuple[float, float, float]:
        """Ramp factor s and its first and second time integrals (the a = 1 motion)."""
        tr = self.ramp_time
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if tr <= 0.0:
            return 1.0, t, 0.5 * t * t
        if t < tr:
            u = t / tr
            s = smooth_ramp(u)[0]
            i1 = tr * u**4 * (2.5 - 3.0 * u + u * u)
            i2 = tr * tr * u**5 * (0.5 - 0.5 * u + u * u / 7.0)
            return s, i1, i2
        tau = t - tr
        return 1.0, 0.5 * tr + tau, tr * tr / 7.0 + 0.5 * tr * tau + 0.5 * tau * tau

    def sample(self, t: float) -> MotionSample:
        """Displacement, velocity and acceleration at time ``t`` [s] (at rest for t <= 0)."""
        s, i1, i2 = self._profile(t)
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        pose[:3] = self.velocity * t + self.acceleration * i2
        vel[:3] = self.velocity + self.acceleration * i1
        acc[:3] = self.acceleration * s
        return MotionSample(t, pose, vel, acc, self.pivot)


class StreamedMotion(MotionSource):
    """Motion set from outside before each step (co-simulation, FMI).

    Call :meth:`set` with the pose, velocity and acceleration (six values in
    :data:`DOFS` order, or a mapping from dof name to value; missing = 0);
    :meth:`sample` returns the last values set, stamped with the time asked for.
    pivot: centre of rotation, tank frame [m] (CaseError unless 3 finite numbers).
    """

    def __init__(self, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.pivot = _pivot(pivot)
        self.pose = np.zeros(6)
        self.vel = np.zeros(6)
        self.acc = np.zeros(6)
        self.time: float | None = None

    @staticmethod
    def _read(values, name: str) -> np.ndarray:
        if values is None:
            return np.zeros(6)
        if isinstance(values, Mapping):
            out = np.zeros(6)
            for key, val in values.items():
                if key not in DOFS:
                    raise CaseError(f"{name}: {key!r} is not a degree of freedom; allowed: {', '.join(DOFS)}")
                out[DOFS.index(key)] = float(val)
            return out
        out = _vec6(values, name)
        if not np.all(np.isfinite(out)):
            raise CaseError(f"{name}: values must be finite (got {out.tolist()})")
        return out

    def set(self, pose: Sequence[float] | Mapping[str, float] | None = None,
            vel: Sequence[float] | Mapping[str, float] | None = None,
            acc: Sequence[float] | Mapping[str, float] | None = None, time: float | None = None) -> None:
        """Set pose [m, rad], velocity and acceleration (SI) for the coming step(s); ``time`` [s]
        is stored as given. CaseError for an unknown dof name or non-finite values in a sequence,
        ValueError for a sequence without 6 entries."""
        self.pose = self._read(pose, "pose")
        self.vel = self._read(vel, "vel")
        self.acc = self._read(acc, "acc")
        self.time = time

    def sample(self, t: float) -> MotionSample:
        """The last values set, at time ``t`` [s]."""
        return MotionSample(t, self.pose.copy(), self.vel.copy(), self.acc.copy(), self.pivot)


def _pivot(value) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise CaseError(f"motion.pivot: must be [x, y, z] in metres (got {value!r})") from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise CaseError(f"motion.pivot: must be [x, y, z] in metres (got {value!r})")
    return p


# the table source and the case-file reader, importable from here
from .motion_table import TableMotion, allowed_table_columns  # noqa: E402,F401
from .motion_config import motion_from_config  # noqa: E402,F401
