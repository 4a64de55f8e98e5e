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

Loads: the solver reports the force and moment of the liquid on the tank in
tank axes about ``tank.reference_point``. :func:`loads_to_earth` turns them
into earth axes (optionally about the pivot); :func:`to_sname` /
:func:`loads_to_sname` / :func:`pose_to_sname` read any of these in SNAME axes.

2D tanks: an x-z tank can only take surge, heave and pitch; a y-z tank sway,
heave and roll (:meth:`MotionSource.check_tank`).
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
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
                            f"not in {', '.join(bad)}")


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
            raise CaseError(f"motion.period must be > 0 s (got {self.period.tolist()})")
        if not np.all(np.isfinite(self.amplitude)) or not np.all(np.isfinite(self.phase)):
            raise CaseError("motion.amplitude and motion.phase must be finite numbers")
        self.ramp_periods = float(ramp_periods)
        if not (self.ramp_periods >= 0.0 and math.isfinite(self.ramp_periods)):
            raise CaseError(f"motion.ramp_periods must be >= 0 (got {ramp_periods})")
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


class _CubicSpline:
    """Interpolating cubic spline with not-a-knot ends, for several columns at once.

    y has shape (n, k), n >= 4 strictly increasing knots t. The second
    derivatives at the knots solve a tridiagonal system (Thomas algorithm).
    """

    def __init__(self, t: np.ndarray, y: np.ndarray):
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64).reshape(len(t), -1)
        n = len(t)
        h = np.diff(t)
        d = np.diff(y, axis=0) / h[:, None]
        m = n - 2
        sub = h[:-1].copy()          # coefficient of M_{i-1} in row i (i = 1..n-2)
        diag = 2.0 * (h[:-1] + h[1:])
        sup = h[1:].copy()           # coefficient of M_{i+1}
        rhs = 6.0 * (d[1:] - d[:-1])
        # not-a-knot: M0 = (1 + h0/h1) M1 - (h0/h1) M2, and the mirror image at the right end
        diag[0] += h[0] + h[0] ** 2 / h[1]
        sup[0] -= h[0] ** 2 / h[1]
        diag[-1] += h[-1] + h[-1] ** 2 / h[-2]
        sub[-1] -= h[-1] ** 2 / h[-2]
        c = np.zeros(m)
        g = np.zeros_like(rhs)
        c[0] = sup[0] / diag[0]
        g[0] = rhs[0] / diag[0]
        for i in range(1, m):
            den = diag[i] - sub[i] * c[i - 1]
            c[i] = sup[i] / den if i < m - 1 else 0.0
            g[i] = (rhs[i] - sub[i] * g[i - 1]) / den
        mi = np.zeros_like(rhs)
        mi[-1] = g[-1]
        for i in range(m - 2, -1, -1):
            mi[i] = g[i] - c[i] * mi[i + 1]
        M = np.zeros_like(y)
        M[1:-1] = mi
        M[0] = (1.0 + h[0] / h[1]) * mi[0] - h[0] / h[1] * mi[1]
        M[-1] = (1.0 + h[-1] / h[-2]) * mi[-1] - h[-1] / h[-2] * mi[-2]
        self.t, self.y, self.h, self.M = t, y, h, M

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second derivative at t (t inside the knot range)."""
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        h = self.h[i]
        a = (self.t[i + 1] - t) / h
        b = 1.0 - a
        y0, y1, m0, m1 = self.y[i], self.y[i + 1], self.M[i], self.M[i + 1]
        val = a * y0 + b * y1 + ((a**3 - a) * m0 + (b**3 - b) * m1) * h * h / 6.0
        der = (y1 - y0) / h + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0
        sec = a * m0 + b * m1
        return val, der, sec


class TableMotion(MotionSource):
    """Motion interpolated from a table of samples.

    Columns: ``time`` [s] (strictly increasing, at least 4 rows) and any of
    :data:`DOFS` (m, rad; missing ones are 0); optionally ``<dof>_vel`` and
    ``<dof>_acc`` (SI) for a dof that is also given.

    Interpolation: each column is an interpolating cubic spline with
    not-a-knot ends (C2). Velocities are the pose spline's first derivative
    unless ``<dof>_vel`` is given (then its own spline); accelerations are the
    spline of ``<dof>_acc`` if given, else the derivative of the given
    velocity's spline, else the pose spline's second derivative. The spline
    interpolates, it does not smooth: filter noisy measured records first.
    Outside [time[0], time[-1]] the end pose is held with zero velocity and
    acceleration (logged once).

    time: (n,) times [s]; columns: the other columns by name, n values each; pivot: centre
    of rotation, tank frame [m]; source: the table's name in messages. CaseError for unknown
    columns, fewer than 4 rows, non-finite values, times not strictly increasing, columns of
    another length, a ``<dof>_vel``/``_acc`` without its dof, or a bad pivot.
    """

    def __init__(self, time: Sequence[float] | np.ndarray, columns: Mapping[str, Sequence[float]],
                 pivot: Sequence[float] = (0.0, 0.0, 0.0), source: str = "motion table") -> None:
        self.source = source
        t = np.asarray(time, dtype=np.float64).reshape(-1)
        allowed = allowed_table_columns()
        for name in columns:
            if name not in allowed or name == "time":
                raise CaseError(f"{source}: unknown column {name!r}; allowed: {', '.join(allowed)}")
        if len(t) < 4:
            raise CaseError(f"{source}: needs at least 4 rows (got {len(t)})")
        if not np.all(np.isfinite(t)):
            raise CaseError(f"{source}: column 'time' holds NaN or infinite values")
        if np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0))
            raise CaseError(f"{source}: time must increase strictly (row {k + 2}: {t[k + 1]} after {t[k]})")
        data = {}
        for name, vals in columns.items():
            a = np.asarray(vals, dtype=np.float64).reshape(-1)
            if a.shape != t.shape:
                raise CaseError(f"{source}: column {name!r} has {a.size} values for {t.size} times")
            if not np.all(np.isfinite(a)):
                raise CaseError(f"{source}: column {name!r} holds NaN or infinite values")
            data[name] = a
        for name in data:
            if name.endswith(("_vel", "_acc")) and name[:-4] not in data:
                raise CaseError(f"{source}: column {name!r} needs the column {name[:-4]!r}")
        self.time = t
        self.columns = data
        self.dofs = tuple(d for d in DOFS if d in data)
        self.pivot = _pivot(pivot)
        names = list(data)
        self._names = names
        self._spline = _CubicSpline(t, np.stack([data[c] for c in names], axis=1)) if names else None
        self._warned = False

    @classmethod
    def from_csv(cls, path: str | Path, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> "TableMotion":
        """Read a CSV with a header row (columns as for the constructor); lines starting with ``#``
        are comments. CaseError for a missing file, an empty table, a missing, repeated or unknown
        column, a row of another length, a cell that is not a number, and as the constructor."""
        path = Path(path)
        if not path.is_file():
            raise CaseError(f"motion.file: {path} does not exist")
        with path.open(newline="") as fh:
            rows = [r for r in csv.reader(line for line in fh if not line.lstrip().startswith("#"))
                    if any(c.strip() for c in r)]
        if not rows:
            raise CaseError(f"{path}: empty motion table")
        header = [c.strip() for c in rows[0]]
        if "time" not in header:
            raise CaseError(f"{path}: no 'time' column (header: {', '.join(header)})")
        if len(set(header)) != len(header):
            raise CaseError(f"{path}: a column appears twice in the header ({', '.join(header)})")
        allowed = allowed_table_columns()
        for name in header:
            if name not in allowed:
                raise CaseError(f"{path}: unknown column {name!r}; allowed: {', '.join(allowed)}")
        values = np.full((len(rows) - 1, len(header)), np.nan)
        for r, row in enumerate(rows[1:]):
            if len(row) != len(header):
                raise CaseError(f"{path}: row {r + 2} has {len(row)} values for {len(header)} columns")
            for c, cell in enumerate(row):
                try:
                    values[r, c] = float(cell)
                except ValueError:
                    raise CaseError(f"{path}: row {r + 2}, column {header[c]!r}: {cell.strip()!r} "
                                    "is not a number") from None
        cols = {name: values[:, c] for c, name in enumerate(header) if name != "time"}
        return cls(values[:, header.index("time")], cols, pivot=pivot, source=str(path))

    def active_dofs(self) -> tuple[str, ...]:
        """The dof whose pose column is not all zero."""
        return tuple(d for d in self.dofs if np.any(self.columns[d] != 0.0))

    def sample(self, t: float) -> MotionSample:
        """The splines at time ``t`` [s]; outside the table the end pose at rest (logged once)."""
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        if self._spline is None:
            return MotionSample(t, pose, vel, acc, self.pivot)
        inside = self.time[0] <= t <= self.time[-1]
        if not inside and not self._warned:
            log.warning("%s: t = %g s is outside the table [%g, %g] s; holding the end pose at rest",
                        self.source, t, self.time[0], self.time[-1])
            self._warned = True
        tc = min(max(t, self.time[0]), self.time[-1])
        val, der, sec = self._spline(tc)
        col = {name: k for k, name in enumerate(self._names)}
        for d in self.dofs:
            i = DOFS.index(d)
            pose[i] = val[col[d]]
            if not inside:
                continue
            if d + "_vel" in col:
                vel[i] = val[col[d + "_vel"]]
                acc[i] = der[col[d + "_vel"]]
            else:
                vel[i] = der[col[d]]
                acc[i] = sec[col[d]]
            if d + "_acc" in col:
                acc[i] = val[col[d + "_acc"]]
        return MotionSample(t, pose, vel, acc, self.pivot)


def allowed_table_columns() -> tuple[str, ...]:
    """Column names a motion table may have."""
    return ("time",) + DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)


def _pivot(value) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise CaseError(f"motion.pivot must be [x, y, z] in metres (got {value!r})") from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise CaseError(f"motion.pivot must be [x, y, z] in metres (got {value!r})")
    return p


# ---------------------------------------------------------------------------
# case file
# ---------------------------------------------------------------------------
def _number(table: dict, key: str, default=None, *, many: bool = False):
    if key not in table:
        if default is None:
            raise CaseError(f"motion.{key}: missing (needed for this kind)")
        return default
    val = table[key]
    vals = val if (many and isinstance(val, (list, tuple))) else [val]
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CaseError(f"motion.{key}: expected a number{' or a list of numbers' if many else ''}, "
                            f"got {val!r}")
    return [float(v) for v in val] if (many and isinstance(val, (list, tuple))) else float(val)


def motion_from_config(table: dict | None, base_dir: Path, gravity: float) -> MotionSource | None:
    """The motion source of a case file's ``[motion]`` table (None for no motion).

    ``kind = "none"`` (default), ``"sine"`` (keys: dof, amplitude, period,
    phase [rad], ramp_periods, pivot) or ``"table"`` (keys: file, relative to
    ``base_dir``, the case file's folder; pivot). ``gravity`` [m/s^2] is used
    to warn when the prescribed vertical acceleration can lift the liquid off
    the floor (|heave acceleration| >= g).
    """
    if not table:
        return None
    if not isinstance(table, dict):
        raise CaseError("motion: expected a table ([motion])")
    kind = table.get("kind", "none")
    if kind not in MOTION_KINDS:
        raise CaseError(f"motion.kind = {kind!r} is not known; allowed: {', '.join(MOTION_KINDS)}")
    allowed = {"none": ("kind",), "sine": SINE_KEYS, "table": TABLE_KEYS}[kind]
    for key in table:
        if key not in allowed:
            raise CaseError(f"motion.{key}: unknown key; allowed: {', '.join(allowed)}")
    if kind == "none":
        return None
    pivot = table.get("pivot", (0.0, 0.0, 0.0))
    if kind == "sine":
        dof = table.get("dof")
        if dof is None:
            raise CaseError("motion.dof: missing (needed for this kind)")
        if not (isinstance(dof, str) or (isinstance(dof, (list, tuple)) and all(isinstance(d, str) for d in dof))):
            raise CaseError(f"motion.dof: expected a name or a list of names of {', '.join(DOFS)}; got {dof!r}")
        src = SineMotion(dof, _number(table, "amplitude", many=True), _number(table, "period", many=True),
                         phase=_number(table, "phase", 0.0, many=True),
                         ramp_periods=_number(table, "ramp_periods", 0.0), pivot=pivot)
        heave = [k for k, d in enumerate(src.dofs) if d == "heave"]
        if heave:
            k = heave[0]
            peak = abs(src.amplitude[k]) * (2.0 * math.pi / src.period[k]) ** 2
            if peak >= gravity:
                log.warning("motion: heave acceleration amplitude %.3g m/s^2 >= g = %.3g m/s^2: "
                            "the liquid leaves the floor", peak, gravity)
        return src
    file = table.get("file")
    if not isinstance(file, str) or not file:
        raise CaseError("motion.file: missing (needed for kind = \"table\"): a CSV path relative to the case file")
    path = Path(file)
    if not path.is_absolute():
        path = Path(base_dir) / path
    return TableMotion.from_csv(path, pivot=pivot)
