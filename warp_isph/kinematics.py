"""Rigid-body kinematics of the tank frame and the axes conventions of its loads (SI, radians).

The conventions (frames, the six degrees of freedom, the pivot) are those of
:mod:`warp_isph.motion`: a tank point ``r`` (tank frame) is at
``X(r) = T + p + R (r - p)`` in the earth frame, ``T`` = (surge, sway, heave),
``p`` the pivot (tank frame), ``R = Rz(yaw) Ry(pitch) Rx(roll)`` tank-to-earth.

* :func:`frame_kinematics` -- pose, velocity and acceleration of the pivot in,
  what the solver needs out (rotation, origin, origin acceleration and angular
  rates in tank axes);
* :func:`quintic_hermite` -- the motion between two instants of known pose,
  velocity and acceleration (what a ship step hands the tank);
* :func:`moment_about`, :func:`loads_to_earth`, :func:`to_sname`,
  :func:`loads_to_sname`, :func:`pose_to_sname` -- loads and poses in other
  points and axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np

if TYPE_CHECKING:
    from .motion import MotionSample

DOFS: tuple[str, ...] = ("surge", "sway", "heave", "roll", "pitch", "yaw")
"""Degrees of freedom, in pose-vector order."""

MOTION_INPUTS: tuple[str, ...] = DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)
"""The 18 motion inputs of the co-simulation interfaces: pose, its rates, its accelerations."""


_INPUT_INDEX = {name: i for i, name in enumerate(MOTION_INPUTS)}


def set_named_inputs(current: np.ndarray, values) -> np.ndarray:
    """A copy of ``current`` (the 18 :data:`MOTION_INPUTS` values) with ``values`` (name -> value)
    set; ValueError, changing nothing, for an unknown name or a non-finite value."""
    return np.array(named_inputs(current, values))


def named_inputs(current, values) -> list[float]:
    """:func:`set_named_inputs` as a list of floats (no array: the reduced-order model's step)."""
    if len(values) == len(MOTION_INPUTS):       # all of them (a slave's held inputs): one pass
        try:
            new = [float(values[name]) for name in MOTION_INPUTS]
        except KeyError:
            pass
        else:
            if math.isfinite(sum(new)):
                return new
    new = [float(c) for c in current]
    for name, value in values.items():
        i = _INPUT_INDEX.get(name)
        if i is None:
            raise ValueError(f"{name!r} is not an input; inputs: {', '.join(MOTION_INPUTS)}")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"input {name} = {v} is not finite")
        new[i] = v
    return new

_SNAME_POSE = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
_SNAME_VEC = np.array([1.0, -1.0, -1.0])


# ---------------------------------------------------------------------------
# kinematics
# ---------------------------------------------------------------------------
def skew(v: Sequence[float]) -> np.ndarray:
    """[v]x, the (3, 3) float64 matrix with [v]x w = v x w, of a 3-vector ``v``."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Tank-to-earth rotation R = Rz(yaw) Ry(pitch) Rx(roll), (3, 3) float64; angles [rad]."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cf, -sf], [0.0, sf, cf]])
    ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
    rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def euler_rate_matrix(roll: float, pitch: float) -> np.ndarray:
    """E with omega (tank axes) = E (roll, pitch, yaw)_dot for z-y-x angles."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])


def euler_rate_matrix_dot(roll: float, pitch: float, roll_dot: float, pitch_dot: float) -> np.ndarray:
    """dE/dt, the time derivative of :func:`euler_rate_matrix` (analytic)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    fd, td = roll_dot, pitch_dot
    return np.array([
        [0.0, 0.0, -ct * td],
        [0.0, -sf * fd, -st * td * sf + ct * cf * fd],
        [0.0, -cf * fd, -st * td * cf - ct * sf * fd],
    ])


def vec6(values: Sequence[float] | np.ndarray | None, name: str) -> np.ndarray:
    """``values`` (None = zeros) as a (6,) float64 array of the six dof; ValueError (naming
    ``name``) unless 6 entries."""
    a = np.zeros(6) if values is None else np.asarray(values, dtype=np.float64).reshape(-1)
    if a.shape != (6,):
        raise ValueError(f"{name} must have 6 entries ({', '.join(DOFS)}), got {a.size}")
    return a


class FrameKinematics(NamedTuple):
    """The tank frame's motion at one instant (what :meth:`warp_isph.Control.set_motion` takes).

    rotation: R, tank-to-earth, (3, 3); origin: earth position of the tank-frame
    origin [m]; origin_velocity: its velocity, earth axes [m/s]; accel: its
    acceleration, *tank axes* [m/s^2]; omega, omega_dot: angular velocity
    [rad/s] and acceleration [rad/s^2], tank axes.
    """

    rotation: np.ndarray
    origin: np.ndarray
    origin_velocity: np.ndarray
    accel: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray


def frame_kinematics(pose: Sequence[float], vel: Sequence[float] | None, acc: Sequence[float] | None,
                     pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> FrameKinematics:
    """The tank frame's motion from the pivot's pose, velocity and acceleration.

    pose: (surge, sway, heave [m], roll, pitch, yaw [rad]); vel, acc: their
    first and second time derivatives (earth-fixed rates: Fossen's eta_dot,
    eta_ddot, not body velocities; None = 0); pivot: the centre of rotation [m], tank
    frame. ValueError unless 6 (pivot: 3) entries. Analytic: omega = E eta_dot[3:], omega_dot = E eta_ddot[3:] +
    dE/dt eta_dot[3:], a_O = R^T T_ddot - omega_dot x p - omega x (omega x p).
    """
    pose, vel, acc = vec6(pose, "pose"), vec6(vel, "vel"), vec6(acc, "acc")
    p = np.asarray(pivot, dtype=np.float64).reshape(3)
    phi, theta, psi = pose[3:]
    rot = rotation_matrix(phi, theta, psi)
    e = euler_rate_matrix(phi, theta)
    omega = e @ vel[3:]
    omega_dot = e @ acc[3:] + euler_rate_matrix_dot(phi, theta, vel[3], vel[4]) @ vel[3:]
    accel = rot.T @ acc[:3] - np.cross(omega_dot, p) - np.cross(omega, np.cross(omega, p))
    return FrameKinematics(rotation=rot, origin=pose[:3] + p - rot @ p,
                           origin_velocity=vel[:3] - rot @ np.cross(omega, p), accel=accel,
                           omega=omega, omega_dot=omega_dot)


def quintic_hermite(start: Sequence[np.ndarray], end: Sequence[np.ndarray], h: float,
                    s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, velocity and acceleration at time ``s`` in [0, h] [s] of the quintic that takes
    ``start`` = (pose, vel, acc) at 0 to ``end`` = (pose, vel, acc) at ``h``, per dof
    (arrays of one shape, e.g. (6,); outputs float64 of that shape; ``h`` > 0).

    The one polynomial of degree 5 matching position, velocity and acceleration at
    both ends: exact for motions up to degree 5, its three outputs consistent
    (the velocity is the pose's derivative) wherever the ends are.
    """
    p0, v0, a0 = (np.asarray(x, dtype=np.float64) for x in start)
    p1, v1, a1 = (np.asarray(x, dtype=np.float64) for x in end)
    u = s / h
    # coefficients of p(u) = sum c_k u^k with v, a scaled by h, h^2
    d = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    dv = (v1 - v0 - a0 * h) * h
    da = (a1 - a0) * h * h
    c3 = 10.0 * d - 4.0 * dv + 0.5 * da
    c4 = -15.0 * d + 7.0 * dv - da
    c5 = 6.0 * d - 3.0 * dv + 0.5 * da
    pose = p0 + v0 * h * u + 0.5 * a0 * h * h * u * u + (c3 + (c4 + c5 * u) * u) * u ** 3
    vel = v0 + a0 * h * u + (3.0 * c3 + (4.0 * c4 + 5.0 * c5 * u) * u) * u * u / h
    accel = a0 + (6.0 * c3 + (12.0 * c4 + 20.0 * c5 * u) * u) * u / (h * h)
    return pose, vel, accel


# ---------------------------------------------------------------------------
# loads and poses in other points and axes
# ---------------------------------------------------------------------------
def moment_about(moment: Sequence[float], force: Sequence[float], from_point: Sequence[float],
                 to_point: Sequence[float]) -> np.ndarray:
    """Moment [N m], (3,), about ``to_point`` of a load (force [N], moment about ``from_point``);
    same axes, points [m]."""
    arm = np.asarray(from_point, dtype=np.float64) - np.asarray(to_point, dtype=np.float64)
    return np.asarray(moment, dtype=np.float64) + np.cross(arm, np.asarray(force, dtype=np.float64))


@dataclass(frozen=True, eq=False)
class EarthLoads:
    """Force [N] and moment [N m] (2D: per metre) of the liquid on the tank, earth
    axes (z up), moment about ``point`` (its earth position [m])."""

    force: np.ndarray
    moment: np.ndarray
    point: np.ndarray


def loads_to_earth(force: Sequence[float], moment: Sequence[float], sample: MotionSample,
                   reference_point: Sequence[float], about: str = "reference") -> EarthLoads:
    """Turn tank-frame loads (about the tank-frame ``reference_point``) into earth axes.

    sample: anything with ``rotation``, ``pivot`` and ``point_to_earth`` (a
    :class:`warp_isph.motion.MotionSample`). F_e = R F_t and M_e = R M_t, with the moment taken about the reference
    point (``about = "reference"``) or about the pivot (``"pivot"``,
    M_t' = M_t + (r_ref - p) x F_t) before rotating. The point moves with
    the tank; its earth position is returned as ``point``. Force [N], moment [N m], (3,)
    each; ValueError for another ``about``.
    """
    if about not in ("reference", "pivot"):
        raise ValueError(f"about = {about!r}; allowed: reference, pivot")
    f = np.asarray(force, dtype=np.float64)
    m = np.asarray(moment, dtype=np.float64)
    ref = np.asarray(reference_point, dtype=np.float64)
    point = ref
    if about == "pivot":
        m = moment_about(m, f, ref, sample.pivot)
        point = sample.pivot
    rot = sample.rotation
    return EarthLoads(force=rot @ f, moment=rot @ m, point=sample.point_to_earth(point))


def to_sname(vec: Sequence[float] | np.ndarray) -> np.ndarray:
    """A vector (force, moment, velocity, position) from z-up axes (tank or earth)
    into SNAME axes (x forward, y starboard, z down): (x, -y, -z).

    The two frames differ by a proper rotation of 180 deg about x, so moments
    (K, M, N) transform like forces (X, Y, Z). ``vec``: (3,) or (n, 3); float64 out, same shape.
    """
    return np.asarray(vec, dtype=np.float64) * _SNAME_VEC


def loads_to_sname(force: Sequence[float] | np.ndarray,
                   moment: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y, Z), (K, M, N) in SNAME axes from a z-up force and moment (same point)."""
    return to_sname(force), to_sname(moment)


def pose_to_sname(pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """The pose in SNAME convention (heave and sway positive down / to starboard,
    pitch bow-up positive, yaw to starboard positive):
    (surge, -sway, -heave, roll, -pitch, -yaw).

    R_sname = D R D with D = diag(1, -1, -1) equals Rz(-yaw) Ry(-pitch) Rx(roll).
    ``pose``: (6,) (or (n, 6)) [m, rad]; float64 out, same shape.
    """
    return np.asarray(pose, dtype=np.float64) * _SNAME_POSE
