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
from .kinematics import DOFS, named_inputs

ROM_FORMAT = "warp_isph rom/1"
INPUT_NAMES: tuple[str, ...] = DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)
OUTPUT_NAMES: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz", "cog_x", "cog_y", "cog_z")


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
    (inputs held over the step; each mode's linear equation integrated exactly),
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
        self.m = np.array([m["mass"] for m in s.modes])
        self.w = np.array([m["omega"] for m in s.modes])
        self.zeta = np.array([m.get("damping_ratio", 0.0) for m in s.modes])
        self.h = np.array([m["height"] for m in s.modes])
        self._m, self._w, self._zeta, self._h = (list(map(float, a)) for a in (self.m, self.w, self.zeta, self.h))
        self._ref, self._pivot = tuple(map(float, self.ref)), tuple(map(float, self.pivot))
        self._rigid = (float(s.rigid_mass), float(s.rigid_height), 0.0, 0.0)
        self._g, self._ml = float(s.gravity), float(s.liquid_mass)
        self._props: dict[float, list[tuple]] = {}
        self._last_dt, self._last_props = None, None
        self._x = [0.0] * len(self._m)                 # modal displacements [m]
        self._v = [0.0] * len(self._m)                 # and velocities [m/s]
        self._inputs = [0.0] * len(INPUT_NAMES)      # plain floats (a step costs microseconds)
        self.time: float | None = None
        self._static = self.loads(self.frame([0.0] * 6, [0.0] * 6, [0.0] * 6), self._x, self._v)
        self._outputs: dict[str, float] = {}

    # -- dynamics (plain floats: a step costs microseconds) ------------------------------
    def frame(self, pose, vel, acc) -> tuple[list, list, list]:
        """(g_t, a_O, omega_dot): gravity and the origin's acceleration [m/s^2] and the angular
        acceleration [rad/s^2], tank axes (:func:`warp_isph.kinematics.frame_kinematics` in floats)."""
        phi, th, psi = pose[3], pose[4], pose[5]
        cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
        r = ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
             (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
             (-st, ct * sf, ct * cf))
        fd, td, pd = vel[3], vel[4], vel[5]
        w = (fd - st * pd, cf * td + ct * sf * pd, -sf * td + ct * cf * pd)
        fa, ta, pa = acc[3], acc[4], acc[5]
        wd = (fa - st * pa - ct * td * pd,
              cf * ta + ct * sf * pa - sf * fd * td + (-st * td * sf + ct * cf * fd) * pd,
              -sf * ta + ct * cf * pa - cf * fd * td + (-st * td * cf - ct * sf * fd) * pd)
        g = self._g
        gt = [-g * r[2][0], -g * r[2][1], -g * r[2][2]]
        p = self._pivot
        a = [r[0][i] * acc[0] + r[1][i] * acc[1] + r[2][i] * acc[2] for i in range(3)]      # R^T T''
        wp = _cross(w, p)
        for i, (x, y) in enumerate(zip(_cross(wd, p), _cross(w, wp))):
            a[i] -= x + y
        return gt, a, list(wd)

    def _forcing(self, frame) -> list[float]:
        """Each mode's body force along e [m/s^2] (at its height)."""
        gt, a, wd = frame
        ax = self.spec.axis
        base = gt[ax] - a[ax]
        slope = -wd[1] if ax == 0 else wd[0]            # -(omega_dot x (0, 0, z)) . e per metre of z
        return [base + slope * hn for hn in self._h]

    def _propagator(self, dt: float) -> list[tuple]:
        """Per mode, the exact step of x'' + 2 zeta w x' + w^2 x = F (F constant) over dt."""
        if dt == self._last_dt:
            return self._last_props
        key = round(dt, 15)
        if key not in self._props:
            props = []
            for w, z in zip(self._w, self._zeta):
                a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
                vals, vecs = np.linalg.eig(a)
                m = (vecs @ np.diag(np.exp(vals * dt)) @ np.linalg.inv(vecs)).real
                props.append((m[0, 0], m[0, 1], m[1, 0], m[1, 1]))
            self._props[key] = props
        self._last_dt, self._last_props = dt, self._props[key]
        return self._last_props

    def loads(self, frame, x: list[float], v: list[float], forcing: list[float] | None = None) -> list[float]:
        """fx, fy, fz [N], mx, my, mz [N m] about the reference point (tank axes), cog_x..z [m] for
        the frame (:meth:`frame`) and the modal displacements ``x`` [m] and velocities ``v`` [m/s]
        (``forcing``: the frame's :meth:`_forcing`, where the caller has it)."""
        s = self.spec
        gt, a, wd = frame
        ax = s.axis
        bx, by, bz = gt[0] - a[0], gt[1] - a[1], gt[2] - a[2]      # the body force at z = 0 ...
        sx, sy = -wd[1], wd[0]                                     # ... and its change per metre of z
        rx, ry, rz = self._ref
        # the rigid part, then each mode: a mass at (0, 0, h) (+ x along the axis), its force
        # m (body force - x'' e); moments about the reference point (plain floats: microseconds)
        items = [self._rigid]
        for mn, hn, wn, zn, fn, xn, vn in zip(self._m, self._h, self._w, self._zeta,
                                                  self._forcing(frame) if forcing is None else forcing, x, v):
            items.append((mn, hn, xn, fn - 2.0 * zn * wn * vn - wn * wn * xn))
        fx_, fy_, fz_, mx_, my_, mz_, c0, c1, c2 = (0.0,) * 9
        along_x = ax == 0
        for m, hgt, xn, xdd in items:
            fx, fy, fz = m * (bx + sx * hgt), m * (by + sy * hgt), m * bz
            px, py, pz = -rx, -ry, hgt - rz
            if along_x:
                fx -= m * xdd
                px += xn
                c0 += m * xn
            else:
                fy -= m * xdd
                py += xn
                c1 += m * xn
            fx_ += fx
            fy_ += fy
            fz_ += fz
            mx_ += py * fz - pz * fy
            my_ += pz * fx - px * fz
            mz_ += px * fy - py * fx
            c2 += m * hgt
        ml = self._ml
        return [fx_, fy_, fz_, mx_, my_, mz_, c0 / ml, c1 / ml, c2 / ml]

    # -- co-simulation interface ---------------------------------------------------
    def setup(self, start_time: float = 0.0) -> None:
        """Start at ``start_time`` [s] with the liquid at rest."""
        self.time = float(start_time)
        self._x = [0.0] * len(self._m)
        self._v = [0.0] * len(self._m)
        self._outputs = self._pack(self.loads(self.frame(*self._motion()), self._x, self._v))

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Inputs by name (:data:`INPUT_NAMES`, in the chosen axes); ValueError for an unknown name or NaN."""
        self._inputs = named_inputs(self._inputs, values)

    def get_inputs(self) -> dict[str, float]:
        """The held inputs by name."""
        return {n: float(v) for n, v in zip(INPUT_NAMES, self._inputs)}

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance by ``step_size`` [s] with the inputs held (each mode integrated exactly)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) before do_step()")
        h = float(step_size)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size must be > 0 s (got {step_size!r})")
        if abs(float(current_time) - self.time) > 1e-9 * max(1.0, abs(self.time)):
            raise ValueError(f"do_step at t = {current_time!r} s, but the tank is at t = {self.time!r} s")
        frame = self.frame(*self._motion())
        x, v = self._x, self._v
        forcing = self._forcing(frame)
        for n, (fn, wn, (a11, a12, a21, a22)) in enumerate(zip(forcing, self._w, self._propagator(h))):
            xp = fn / (wn * wn)                     # the particular (static) solution
            dx, dv = x[n] - xp, v[n]
            x[n], v[n] = xp + a11 * dx + a12 * dv, a21 * dx + a22 * dv
        self.time = float(current_time) + h
        self._outputs = self._pack(self.loads(frame, x, v, forcing))

    def get_outputs(self) -> dict[str, float]:
        """Outputs by name (:data:`OUTPUT_NAMES`)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) first")
        return dict(self._outputs)

    def outputs_for(self, values: Mapping[str, float]) -> dict[str, float]:
        """The outputs of the present state with the inputs ``values`` (by name, as :meth:`set_inputs`)
        in place of the held ones: the loads' direct dependence on the motion (the rigid mass's
        inertia, the modes' body force), e.g. the loads at the end of a step with the motion there.
        The state and the held inputs stay as they are."""
        held = self._inputs
        try:
            self._inputs = named_inputs(held, values)
            return self._pack(self.loads(self.frame(*self._motion()), self._x, self._v))
        finally:
            self._inputs = held

    def get_state(self) -> dict:
        """Everything the next steps depend on (a dict of copies)."""
        return {"time": self.time, "x": np.array([self._x, self._v]), "inputs": np.array(self._inputs),
                "outputs": dict(self._outputs)}

    def set_state(self, state: Mapping) -> None:
        """Go back to a :meth:`get_state`; ValueError for a state of another ROM."""
        x = np.asarray(state["x"], dtype=np.float64)
        if x.shape != (2, len(self._m)):
            raise ValueError(f"a state of shape {x.shape} does not fit this ROM ({len(self._m)} modes)")
        self.time = state["time"]
        self._x, self._v = [float(c) for c in x[0]], [float(c) for c in x[1]]
        self._inputs = [float(c) for c in np.asarray(state["inputs"], dtype=np.float64)]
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
    def _motion(self) -> tuple[list, list, list]:
        u = self._inputs
        pose, vel, acc = u[0:6], u[6:12], u[12:18]
        if self.axes == "sname":
            pose, vel, acc = ([r[k] * _SNAME_POSE[k] for k in range(6)] for r in (pose, vel, acc))
        return pose, vel, acc

    def _pack(self, values: list[float]) -> dict[str, float]:
        v = list(values)
        if not self.include_static:
            for i in range(6):
                v[i] -= self._static[i]
        if self.axes == "sname":
            v = [c * (1.0, -1.0, -1.0)[i % 3] for i, c in enumerate(v)]
        return dict(zip(OUTPUT_NAMES, v))


_SNAME_POSE = (1.0, -1.0, -1.0, 1.0, -1.0, -1.0)


def _cross(a, b) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
