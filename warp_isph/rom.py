"""A reduced-order tank: a rigid mass and one spring-mass-damper per sloshing mode (numpy only).

The equivalent mechanical model of a liquid in a rectangular tank (Graham & Rodriguez 1952;
Abramson 1966; Ibrahim 2005), for the horizontal direction ``e`` of the tank frame the
sloshing runs along (x for a 2D x-z section, y for y-z):

* the rigid mass m_0 at height h_0 and the modal masses m_n at heights h_n (tank frame, above
  the floor) move with the tank; mode n also slides by x_n along e:
  x_n'' + 2 zeta_n omega_n x_n' + omega_n^2 x_n = f_n . e, with f_n the body force per unit
  mass at (0, 0, h_n) in the tank frame, g - a_O - omega_dot x r (linear: no centrifugal or
  Coriolis terms);
* the force of the liquid on the tank: m_0 f_0 + sum m_n (f_n - x_n'' e); its moment about
  the reference point: the same forces at the masses' positions, mode n's at (0, 0, h_n) +
  x_n e (its weight on the displaced mass is the free-surface effect: sum m_n g / omega_n^2
  = rho g L^3 / 12 per metre for a rectangle).

Linear theory of a rectangle (length L along e, depth h, per metre of width in 2D):
k_n = (2n - 1) pi / L, omega_n^2 = g k_n tanh(k_n h),
m_n = m_l 8 tanh(k_n h) / ((2n - 1)^3 pi^3 h / L), h_n = h - 2 tanh(k_n h / 2) / k_n,
m_0 = m_l - sum m_n with m_0 h_0 + sum m_n h_n = m_l h / 2 (the liquid's centre of gravity).
The heights are those of a model whose displaced masses' weight carries the floor pressure's
moment: the potential-flow moment of mode n, walls and floor, sits at
h - 1/(k_n tanh(k_n h)) + 2/(k_n sinh(k_n h)), and g / omega_n^2 of that is the weight term's.

:class:`TankROM` has the co-simulation interface of
:class:`warp_isph.adapters.fmi.TankCoSimulation` (the same inputs, the load and centre of
gravity outputs, get/set/serialize state), so a master can swap one for the other.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from .errors import CaseError
from .kinematics import DOFS, frame_kinematics, pose_to_sname, to_sname

ROM_FORMAT = "warp_isph rom/1"
INPUT_NAMES: tuple[str, ...] = DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)
OUTPUT_NAMES: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz", "cog_x", "cog_y", "cog_z")
SUBSTEPS_PER_PERIOD = 40


def linear_modes(length: float, depth: float, liquid_mass: float, gravity: float = 9.81,
                 modes: int = 3) -> list[dict]:
    """Linear theory of a rectangular tank: per mode n = 1..``modes`` (odd wave numbers) its
    omega [rad/s], mass [kg, per metre in 2D] and height [m above the floor]."""
    out = []
    for n in range(1, modes + 1):
        k = (2 * n - 1) * math.pi / length
        out.append({"omega": math.sqrt(gravity * k * math.tanh(k * depth)),
                    "mass": liquid_mass * 8.0 * math.tanh(k * depth) / ((2 * n - 1) ** 3 * math.pi ** 3 * depth
                                                                       / length),
                    "height": depth - 2.0 * math.tanh(0.5 * k * depth) / k, "damping_ratio": 0.0})
    return out


def rigid_part(liquid_mass: float, depth: float, modes: list[dict]) -> tuple[float, float]:
    """(m_0, h_0): the rigid mass and its height that keep the total mass and the centre of
    gravity (h / 2 above the floor) of the liquid."""
    m0 = liquid_mass - sum(m["mass"] for m in modes)
    if m0 <= 0.0:
        raise CaseError(f"the modal masses ({sum(m['mass'] for m in modes):.4g}) reach the liquid mass "
                        f"({liquid_mass:.4g}): no rigid part is left")
    return m0, (liquid_mass * 0.5 * depth - sum(m["mass"] * m["height"] for m in modes)) / m0


@dataclass
class RomSpec:
    """The identified model (``rom.json``): dof ("surge" or "sway"), axis (0 = x, 1 = y), liquid
    mass [kg; 2D per metre], depth [m], reference point [m] (tank frame), gravity [m/s^2],
    rigid mass and height, modes (omega, mass, damping_ratio, height)."""

    dof: str
    axis: int
    liquid_mass: float
    depth: float
    reference_point: tuple[float, float, float]
    gravity: float
    rigid_mass: float
    rigid_height: float
    modes: list[dict]
    dim: int = 2
    plane: str = "xz"

    @classmethod
    def read(cls, path: str | Path) -> "RomSpec":
        """Read ``rom.json``; CaseError when it is not a warp_isph ROM."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise CaseError(f"{path}: cannot read a ROM ({exc}); allowed: a rom.json written by warp-isph rom") \
                from None
        if data.get("format") != ROM_FORMAT:
            raise CaseError(f"{path}: not a warp_isph ROM (format {data.get('format')!r})")
        keys = ("dof", "axis", "liquid_mass", "depth", "reference_point", "gravity", "rigid_mass", "rigid_height",
                "modes", "dim", "plane")
        return cls(**{k: data[k] for k in keys})


class TankROM:
    """The reduced-order tank with the co-simulation interface of the SPH tank's
    :class:`~warp_isph.adapters.fmi.TankCoSimulation`: ``setup``, ``set_inputs``, ``do_step``
    (inputs held over the step; RK4 sub-steps of at most 1/40 of the fastest mode's period),
    ``get_outputs`` (fx..mz [N, N m; 2D per metre] about the reference point, tank axes, and
    cog_x..z [m]), ``get_state`` / ``set_state`` / ``serialize_state`` / ``deserialize_state``.

    spec: a :class:`RomSpec` or a ``rom.json`` path; axes: "z-up" or "sname"; include_static:
    False subtracts the loads of the liquid at rest in the upright tank; pivot: centre of
    rotation [m], tank frame (None = the reference point).
    """

    output_names = OUTPUT_NAMES
    input_names = INPUT_NAMES

    def __init__(self, spec, *, axes: str = "z-up", include_static: bool = True, pivot=None):
        self.spec = spec if isinstance(spec, RomSpec) else RomSpec.read(spec)
        if axes not in ("z-up", "sname"):
            raise CaseError(f"axes = {axes!r} is not known; allowed: z-up, sname")
        self.axes, self.include_static = axes, bool(include_static)
        s = self.spec
        self.ref = np.asarray(s.reference_point, dtype=np.float64)
        self.pivot = self.ref.copy() if pivot is None else np.asarray(pivot, dtype=np.float64).reshape(3)
        self.e = np.eye(3)[s.axis]
        self.m = np.array([m["mass"] for m in s.modes])
        self.w = np.array([m["omega"] for m in s.modes])
        self.zeta = np.array([m.get("damping_ratio", 0.0) for m in s.modes])
        self.h = np.array([m["height"] for m in s.modes])
        self.dt_max = 2.0 * math.pi / float(self.w.max()) / SUBSTEPS_PER_PERIOD if len(self.w) else math.inf
        self.x = np.zeros((2, len(self.m)))            # modal displacement [m] and velocity [m/s]
        self._inputs = np.zeros(len(INPUT_NAMES))
        self.time: float | None = None
        self._static = self._loads(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((2, len(self.m))))
        self._outputs: dict[str, float] = {}

    # -- dynamics ---------------------------------------------------------------
    def _body_force(self, k, z: np.ndarray) -> np.ndarray:
        """(len(z), 3): g - a_O - omega_dot x r at r = (0, 0, z), tank axes."""
        g_t = k.rotation.T @ np.array([0.0, 0.0, -self.spec.gravity])
        r = np.zeros((len(z), 3))
        r[:, 2] = z
        return g_t - k.accel - np.cross(k.omega_dot, r)

    def _rhs(self, k, x: np.ndarray) -> np.ndarray:
        f = self._body_force(k, self.h) @ self.e
        return np.stack([x[1], f - 2.0 * self.zeta * self.w * x[1] - self.w ** 2 * x[0]])

    def _loads(self, pose, vel, acc, x) -> np.ndarray:
        s = self.spec
        k = frame_kinematics(pose, vel, acc, self.pivot)
        f_all = self._body_force(k, np.concatenate([[s.rigid_height], self.h]))
        xdd = self._rhs(k, x)[1]
        forces = np.vstack([s.rigid_mass * f_all[0], self.m[:, None] * (f_all[1:] - xdd[:, None] * self.e)])
        pos = np.zeros((len(self.m) + 1, 3))
        pos[:, 2] = np.concatenate([[s.rigid_height], self.h])
        pos[1:] += x[0][:, None] * self.e
        moment = np.cross(pos - self.ref, forces).sum(axis=0)
        masses = np.concatenate([[s.rigid_mass], self.m])
        cog = (masses[:, None] * pos).sum(axis=0) / s.liquid_mass
        return np.concatenate([forces.sum(axis=0), moment, cog])

    # -- co-simulation interface ---------------------------------------------------
    def setup(self, start_time: float = 0.0) -> None:
        """Start at ``start_time`` [s] with the liquid at rest."""
        self.time = float(start_time)
        self.x[:] = 0.0
        self._outputs = self._pack(self._loads(*self._motion(), self.x))

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Inputs by name (:data:`INPUT_NAMES`, in the chosen axes); ValueError for an unknown name or NaN."""
        new = self._inputs.copy()
        for name, value in values.items():
            if name not in INPUT_NAMES:
                raise ValueError(f"{name!r} is not an input; inputs: {', '.join(INPUT_NAMES)}")
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"input {name} = {v} is not finite")
            new[INPUT_NAMES.index(name)] = v
        self._inputs = new

    def get_inputs(self) -> dict[str, float]:
        """The held inputs by name."""
        return {n: float(v) for n, v in zip(INPUT_NAMES, self._inputs)}

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance by ``step_size`` [s] with the inputs held (RK4 sub-steps)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) before do_step()")
        h = float(step_size)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size must be > 0 s (got {step_size!r})")
        if abs(float(current_time) - self.time) > 1e-9 * max(1.0, abs(self.time)):
            raise ValueError(f"do_step at t = {current_time!r} s, but the tank is at t = {self.time!r} s")
        pose, vel, acc = self._motion()
        k = frame_kinematics(pose, vel, acc, self.pivot)
        n = max(1, math.ceil(h / self.dt_max - 1e-9))
        dt = h / n
        x = self.x
        for _ in range(n):
            k1 = self._rhs(k, x)
            k2 = self._rhs(k, x + 0.5 * dt * k1)
            k3 = self._rhs(k, x + 0.5 * dt * k2)
            k4 = self._rhs(k, x + dt * k3)
            x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.x = x
        self.time = float(current_time) + h
        self._outputs = self._pack(self._loads(pose, vel, acc, x))

    def get_outputs(self) -> dict[str, float]:
        """Outputs by name (:data:`OUTPUT_NAMES`)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) first")
        return dict(self._outputs)

    def get_state(self) -> dict:
        """Everything the next steps depend on (a dict of copies)."""
        return {"time": self.time, "x": self.x.copy(), "inputs": self._inputs.copy(), "outputs": dict(self._outputs)}

    def set_state(self, state: Mapping) -> None:
        """Go back to a :meth:`get_state`; ValueError for a state of another ROM."""
        x = np.asarray(state["x"], dtype=np.float64)
        if x.shape != self.x.shape:
            raise ValueError(f"a state of {x.shape[1]} modes does not fit this ROM ({self.x.shape[1]} modes)")
        self.time, self.x = state["time"], x.copy()
        self._inputs = np.asarray(state["inputs"], dtype=np.float64).copy()
        self._outputs = dict(state["outputs"])

    def serialize_state(self) -> bytes:
        """:meth:`get_state` as bytes (an .npz with a JSON header, no pickles)."""
        st = self.get_state()
        buf = io.BytesIO()
        header = json.dumps({"format": ROM_FORMAT, "time": st["time"], "outputs": st["outputs"]}).encode()
        np.savez(buf, x=st["x"], inputs=st["inputs"], header=np.frombuffer(header, dtype=np.uint8))
        return buf.getvalue()

    def deserialize_state(self, data: bytes) -> None:
        """:meth:`set_state` from :meth:`serialize_state`'s bytes; ValueError for foreign bytes."""
        try:
            with np.load(io.BytesIO(bytes(data)), allow_pickle=False) as z:
                header = json.loads(z["header"].tobytes().decode())
                x, inputs = z["x"].copy(), z["inputs"].copy()
        except Exception as exc:  # noqa: BLE001 - any damage is the same message
            raise ValueError(f"cannot read a ROM state: {type(exc).__name__}") from None
        if header.get("format") != ROM_FORMAT:
            raise ValueError("not a warp_isph ROM state")
        self.set_state({"time": header["time"], "x": x, "inputs": inputs, "outputs": header["outputs"]})

    # -- helpers ----------------------------------------------------------------------
    def _motion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = self._inputs.reshape(3, 6).copy()
        if self.axes == "sname":
            u = np.stack([pose_to_sname(row) for row in u])
        return u[0], u[1], u[2]

    def _pack(self, values: np.ndarray) -> dict[str, float]:
        v = values.copy()
        if not self.include_static:
            v[:6] -= self._static[:6]
        out = np.concatenate([to_sname(v[0:3]), to_sname(v[3:6]), to_sname(v[6:9])]) if self.axes == "sname" else v
        return {n: float(x) for n, x in zip(OUTPUT_NAMES, out)}
