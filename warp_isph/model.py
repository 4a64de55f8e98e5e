"""Model (what a run does not change), State (what it does), Control (what the outside sets).

Frame: the tank frame, right-handed, z up, origin at the centre of the tank
floor. A 2D tank lies in the x-z plane (``plane = "xz"``) or the y-z plane
(``plane = "yz"``); its out-of-plane coordinate is 0 and every extensive
quantity (mass, force, moment) is per metre of out-of-plane width.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import warp as wp

from .kernels.types import Fields, FrameMotion, fields
from .kinematics import FrameKinematics, frame_kinematics

FLUID = 0
WALL = 1


@dataclass
class Tank:
    """Rectangular tank: ``size`` = (L, H) in 2D or (Lx, Ly, H) in 3D [m]."""

    size: tuple[float, ...]
    plane: str = "xz"
    reference_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    closed: bool = True

    @property
    def dim(self) -> int:
        """Spatial dimension: 2 or 3 (the length of ``size``)."""
        return len(self.size)

    @property
    def height(self) -> float:
        """Tank height H [m] (the last entry of ``size``)."""
        return float(self.size[-1])

    def horizontal_axes(self) -> tuple[int, ...]:
        """Tank-frame axes (0 = x, 1 = y) that the horizontal sizes run along."""
        if self.dim == 3:
            return (0, 1)
        return (0,) if self.plane == "xz" else (1,)

    def lengths3(self) -> np.ndarray:
        """(Lx, Ly, H) [m], shape (3,), float64; the out-of-plane length of a 2D tank is 0."""
        out = np.zeros(3)
        for ax, length in zip(self.horizontal_axes(), self.size[:-1]):
            out[ax] = length
        out[2] = self.height
        return out


ARRAY_FIELDS = ("particle_x", "particle_v", "particle_rho", "particle_p", "particle_v_star")
SCALAR_FIELDS = ("steps", "last_dt", "relaxation_dt", "stable_dt")


class State:
    """Everything a step carries to the next (SI): a snapshot of it, assigned back, steps again
    bit for bit.

    Arrays (length n = fluid + wall particles, fluid first, tank frame):
        particle_x: positions [m], vec3.
        particle_v: velocities [m/s] (wall particles 0).
        particle_rho: summation density of the last step [kg/m^3].
        particle_p: pressure of the last step [Pa] (the next solve's warm start).
        particle_v_star: the last step's predicted velocity [m/s] (the next stable_dt's
            pressure-acceleration estimate).
    Scalars (host):
        steps: steps taken to reach this state.
        last_dt: the step that produced it [s] (0 before the first).
        relaxation_dt: the running-mean time scale of the PPE's density term [s].
        stable_dt: what :meth:`SolverISPH.stable_dt` last returned for it [s] (0: never asked).

    ``n``: particle count; ``device``: where the arrays live; ``n_fluid``: fluid particles
    (None: all ``n``). The arrays start at zero, the scalars at 0.
    """

    def __init__(self, n: int, device: wp.DeviceLike, n_fluid: int | None = None) -> None:
        self.n = int(n)
        self.n_fluid = int(n if n_fluid is None else n_fluid)
        self.device = device
        self.particle_x = wp.zeros(n, dtype=wp.vec3, device=device)
        self.particle_v = wp.zeros(n, dtype=wp.vec3, device=device)
        self.particle_rho = wp.zeros(n, dtype=float, device=device)
        self.particle_p = wp.zeros(n, dtype=float, device=device)
        self.particle_v_star = wp.zeros(n, dtype=wp.vec3, device=device)
        self.steps = 0
        self.last_dt = 0.0
        self.relaxation_dt = 0.0
        self.stable_dt = 0.0

    def fields(self) -> Fields:
        """The state's positions, velocities and densities as one kernel argument (made once: the
        arrays of a state never change, only their values)."""
        f = self.__dict__.get("_fields")
        if f is None:
            f = self._fields = fields(self.particle_x, self.particle_v, self.particle_rho)
        return f

    def check_same_layout(self, other: "State", what: str = "state") -> None:
        """Raise ValueError unless ``other`` is a State with this state's particle counts;
        ``what`` names it in the message."""
        if not isinstance(other, State):
            raise ValueError(f"{what}: expected a warp_isph State, got {type(other).__name__}")
        if (other.n, other.n_fluid) != (self.n, self.n_fluid):
            raise ValueError(f"{what}: {other.n} particles ({other.n_fluid} fluid), this model has {self.n} "
                             f"({self.n_fluid} fluid): a state of another model")

    def assign(self, other: "State") -> None:
        """Copy ``other`` (of the same model: same particle counts) into this state, arrays and
        scalars; raises ValueError otherwise."""
        self.check_same_layout(other)
        for name in ARRAY_FIELDS:
            getattr(self, name).assign(getattr(other, name))
        for name in SCALAR_FIELDS:
            setattr(self, name, getattr(other, name))

    def to_numpy(self) -> dict[str, np.ndarray]:
        """The arrays as numpy copies, keyed by field name: (n, 3) float32 for vec3 fields, (n,)
        float32 otherwise (the scalars: :meth:`scalars`)."""
        return {name: getattr(self, name).numpy().copy() for name in ARRAY_FIELDS}

    def from_numpy(self, data: dict[str, np.ndarray]) -> None:
        """Set arrays from numpy (a subset of ARRAY_FIELDS; each of this state's length n);
        ValueError for an unknown field or a wrong length."""
        for name, values in data.items():
            if name not in ARRAY_FIELDS:
                raise ValueError(f"unknown state field {name!r}; allowed: {', '.join(ARRAY_FIELDS)}")
            if len(values) != self.n:
                raise ValueError(f"{name}: {len(values)} values for {self.n} particles")
            getattr(self, name).assign(values)

    def scalars(self) -> dict:
        """The host scalars (SCALAR_FIELDS: steps, last_dt [s], relaxation_dt [s], stable_dt [s])
        as a dict."""
        return {name: getattr(self, name) for name in SCALAR_FIELDS}

    def set_scalars(self, values: dict) -> None:
        """Set the host scalars from a dict like :meth:`scalars`' (a missing key: 0)."""
        self.steps = int(values.get("steps", 0))
        for name in ("last_dt", "relaxation_dt", "stable_dt"):
            setattr(self, name, float(values.get(name, 0.0)))


class Control:
    """What the outside world sets before each step: the tank frame's motion.

    The solver reads it from ``frame`` (a one-element device array of
    :class:`FrameMotion`: gravity, origin acceleration, angular velocity and
    acceleration, all in tank axes). ``rotation`` (tank-to-earth, (3, 3)) and
    ``origin`` (earth position of the tank-frame origin [m]) are kept on the
    host for earth-frame outputs; ``motion`` is the host copy of ``frame``.
    Setting the motion allocates no Warp array (a host buffer copied into
    ``frame``).

    ``gravity``: |g| [m/s^2], along -z of the earth frame; ``device``: where ``frame`` lives.
    Starts upright and at rest (:meth:`set_motion` with its defaults).
    """

    def __init__(self, gravity: float, device: wp.DeviceLike) -> None:
        self.device = wp.get_device(device)
        self.gravity_earth = np.array([0.0, 0.0, -gravity])
        self.frame = wp.zeros(1, dtype=FrameMotion, device=self.device)
        if self.device.is_cpu:
            self._host = self.frame
        else:
            self._host = wp.zeros(1, dtype=FrameMotion, device="cpu", pinned=True)
        self._host_values = self._host.numpy().view(np.float32).reshape(4, 3)   # gravity, accel, omega, omega_dot
        self.rotation = np.eye(3)
        self.origin = np.zeros(3)
        self.set_motion()

    @property
    def motion(self) -> FrameMotion:
        """The frame motion last set (a host-side :class:`FrameMotion`, tank axes, SI)."""
        fm = FrameMotion()
        g, a, w, wd = (wp.vec3(*row) for row in self._host_values.astype(np.float64))
        fm.gravity, fm.accel, fm.omega, fm.omega_dot = g, a, w, wd
        return fm

    def set_motion(self, rotation: np.ndarray | None = None, origin: Sequence[float] | None = None,
                   accel: Sequence[float] = (0.0, 0.0, 0.0), omega: Sequence[float] = (0.0, 0.0, 0.0),
                   omega_dot: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Set the frame's pose and motion (vectors in tank axes, SI).

        rotation: 3x3 tank-to-earth rotation matrix (identity = upright);
        origin: earth position of the tank-frame origin [m];
        accel: acceleration of the tank-frame origin [m/s^2];
        omega, omega_dot: angular velocity [rad/s] and acceleration [rad/s^2].
        ValueError (nothing changed) for non-finite values or a rotation that is
        not proper (R^T R = I within 1e-6, det R = +1).
        """
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        org = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
        vecs = {"accel": accel, "omega": omega, "omega_dot": omega_dot, "origin": org}
        values = np.empty((4, 3))
        for k, (name, val) in enumerate(vecs.items()):
            a = np.asarray(val, dtype=np.float64)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ValueError(f"set_motion: {name} = {val!r}: expected 3 finite numbers")
            if k < 3:
                values[k + 1] = a
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise ValueError("set_motion: rotation must be a finite 3x3 matrix")
        if np.max(np.abs(rot.T @ rot - np.eye(3))) > 1e-6 or np.linalg.det(rot) < 0.0:
            raise ValueError("set_motion: rotation is not a proper rotation (R^T R = I within 1e-6, det R = +1)")
        self.rotation = rot
        self.origin = org
        values[0] = rot.T @ self.gravity_earth
        self._host_values[:] = values
        if self._host is not self.frame:
            wp.copy(self.frame, self._host)

    def set_pivot_motion(self, pose: Sequence[float], vel: Sequence[float] | None = None,
                         acc: Sequence[float] | None = None,
                         pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> FrameKinematics:
        """Set the frame's motion from the pivot's pose, velocity and acceleration (6 DOF).

        pose: (surge, sway, heave [m], roll, pitch, yaw [rad]) in earth axes,
        z-y-x angles; vel, acc: their time derivatives [m/s, rad/s; m/s^2,
        rad/s^2] (None = 0); pivot: the centre of rotation [m], tank frame.
        The origin acceleration (with -omega_dot x p - omega x (omega x p)) and
        the angular rates are computed here (:func:`warp_isph.kinematics.frame_kinematics`).
        Returns them; ValueError for non-finite input or vectors of the wrong length
        (nothing changed).
        """
        k = frame_kinematics(pose, vel, acc, pivot)
        self.set_motion(rotation=k.rotation, origin=k.origin, accel=k.accel, omega=k.omega, omega_dot=k.omega_dot)
        return k


@dataclass
class Model:
    """Static description of a run (SI). Create states and controls from it.

    ``kernel`` and ``h`` are the smoothing kernel and length the particles were
    laid out for (rest densities, wall layers); ``scheme`` names the numerical
    scheme (:data:`warp_isph.config.SCHEMES`) the solver runs on this model.
    """

    tank: Tank
    spacing: float
    h: float                    # smoothing length [m] (support 2h)
    rest_density: float
    viscosity: float
    gravity: float
    particle_mass: float
    rho_ref: float
    n_fluid: int
    n_wall: int
    wall_layers: int
    initial_x: np.ndarray
    full_tank_x: np.ndarray
    still_water_level: float
    kernel: str = "wendland"
    scheme: str = "default"
    rest_density_particles: np.ndarray | None = None
    device: object = None
    info: dict = field(default_factory=dict)

    @property
    def dim(self) -> int:
        """Spatial dimension (2 or 3), the tank's."""
        return self.tank.dim

    @property
    def n(self) -> int:
        """Particle count, fluid plus wall."""
        return self.n_fluid + self.n_wall

    @property
    def liquid_mass(self) -> float:
        """Mass of the liquid [kg], per metre of width in 2D [kg/m]."""
        return self.n_fluid * self.particle_mass

    def rest_densities(self) -> np.ndarray:
        """Every particle's density in the resting, completely filled tank [kg/m^3], (n,): rho_ref
        for fluid, a wall particle's own (its outer layers' supports are cut). ValueError if the
        model has none."""
        if self.rest_density_particles is None:
            raise ValueError("the model has no rest densities: build it with ModelBuilder")
        return self.rest_density_particles

    def particle_kind(self) -> np.ndarray:
        """Each particle's kind, (n,) int32: FLUID (0) for the first n_fluid, WALL (1) after."""
        kind = np.full(self.n, WALL, dtype=np.int32)
        kind[: self.n_fluid] = FLUID
        return kind

    def state(self) -> State:
        """A new State on the model's device: positions ``initial_x``, density ``rho_ref``,
        everything else 0."""
        s = State(self.n, self.device, self.n_fluid)
        s.particle_x.assign(self.initial_x.astype(np.float32))
        s.particle_rho.fill_(self.rho_ref)
        return s

    def control(self) -> Control:
        """A new Control (upright, at rest) with the model's gravity, on its device."""
        return Control(self.gravity, self.device)
