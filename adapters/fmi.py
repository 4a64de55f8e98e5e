"""FMI co-simulation of a warp_isph tank: a Python co-simulation object and an FMI 2.0 FMU.

Two layers, the second on the first:

* :class:`TankCoSimulation` -- the FMI-style interface in plain Python (no FMU,
  no pythonfmu): ``setup(start_time)``, ``set_inputs(mapping)``,
  ``do_step(t, h)``, ``get_outputs()``, ``get_state()`` / ``set_state()`` and
  ``serialize_state()`` / ``deserialize_state()`` on top of
  :class:`warp_isph.runner.Simulation`, with the tank motion streamed in through
  :class:`warp_isph.motion.StreamedMotion`.
* :func:`build_fmu` (:mod:`warp_isph.adapters.fmu_build`; the slave class in
  :mod:`warp_isph.adapters.fmu_slave`) -- an FMI 2.0 co-simulation FMU of a case, built with
  pythonfmu (``warp-isph fmu CASE -o tank.fmu [--set key=value ...]``), plus
  the OSP model description ``WarpIsphTank_OspModelDescription.xml`` beside it.

Variables (names are the interface; SI units)
---------------------------------------------
===========================  ==========  ==========================================
name                         causality   meaning
===========================  ==========  ==========================================
surge, sway, heave           input       translation of the tank frame [m]
roll, pitch, yaw             input       z-y-x (yaw-pitch-roll) angles [rad]
<dof>_vel                    input       their time derivatives [m/s, rad/s]
<dof>_acc                    input       second derivatives [m/s^2, rad/s^2]
fx, fy, fz                   output      force of the liquid on the tank [N]
mx, my, mz                   output      its moment about the reference point [N m]
cog_x, cog_y, cog_z          output      liquid centre of gravity, tank frame [m]
eta_<probe>                  output      free-surface elevation at a wave probe [m]
p_<probe>                    output      pressure at a pressure probe [Pa]
case                         parameter   built-in case name or TOML path
spacing                      parameter   particle spacing [m], 0 = the case's
device                       parameter   Warp device ("cpu", "cuda:0", ...)
axes                         parameter   "z-up" or "sname" (inputs and outputs)
include_static               parameter   true: total loads; false: minus the loads
                                         of the liquid at rest in the upright tank
pivot_x, pivot_y, pivot_z    parameter   centre of rotation [m], tank frame z up like
                                         the case file (start: the reference point)
===========================  ==========  ==========================================

2D cases: forces are per metre of out-of-plane width [N/m], moments [N m/m];
the units in the model description say so. A 2D tank can only move in its
plane (``plane = "yz"``: sway, heave, roll; ``"xz"``: surge, heave, pitch);
the other inputs are ignored (a warning is logged once when one is non-zero).

Frames and signs
----------------
The motion is that of :mod:`warp_isph.motion`: the
translations move the pivot along the earth (rest) axes, the angles rotate
the tank about the pivot, R = Rz(yaw) Ry(pitch) Rx(roll). The inputs are
that pose (Fossen's eta, earth-fixed) and its time derivatives -- not body
velocities (Fossen's nu): a ship model in body axes sends
eta_dot = J(eta) nu and its derivative. The loads are in
tank (body) axes, about ``tank.reference_point`` of the case; the pivot
defaults to that point, so a ship model that sends its motion about its own
reference point and reads the moment back about the same point needs no
transfer. ``axes = "z-up"``: the tank frame (z up; with x forward, y to port).
``axes = "sname"``: SNAME / Fossen axes, x forward, y starboard, z down, for
inputs and outputs alike -- translations, velocities, accelerations, forces,
moments and centre of gravity read (x, -y, -z), angles
(roll, -pitch, -yaw) (:func:`warp_isph.motion.pose_to_sname`).

Inputs are held over a communication step (zero-order hold); the solver
advances exactly to t + h in even sub-steps no longer than its stable time
step. Outputs have no direct feed-through: they are those of the state at the
end of the last step (at the start, before any step: the loads of the liquid
at rest in the upright tank, the initial centre of gravity and probe values).

Which Python runs the FMU, and how it finds warp_isph
-----------------------------------------------------
A pythonfmu FMU carries Python source, not a compiled model: its binary
(``binaries/linux64/WarpIsphTank.so``) embeds the Python interpreter it finds
in the host process and imports the slave script from ``resources/``. In a
Python host (fmpy, libcosimpy) that is the host's own interpreter: the FMU
imports ``warp_isph``, ``warp`` and ``numpy`` from the host's environment
(``sys.path``), so install warp-isph there (``pip install warp-isph[fmi]``).
A C/C++ host (cosim CLI, a ship simulator) must have ``libpython3.X.so`` of a
Python with warp-isph installed loaded before the FMU, e.g.
``LD_PRELOAD=$(python -c "import sysconfig,os;print(os.path.join(sysconfig.get_config_var('LIBDIR'),
sysconfig.get_config_var('LDLIBRARY')))") cosim run ...``, and ``PYTHONPATH`` / ``PYTHONHOME`` pointing at
that environment. The FMU carries the case itself (``resources/warp_isph_fmu.json``, with the
``--set`` overrides applied), so it does not need the case file at run time.

Errors
------
pythonfmu maps a Python exception to fmi2Fatal, so nothing here raises into
the host: a bad parameter (unknown case, bad spacing or axes) is logged
(fmi2Error category) when the FMU leaves initialization mode, and every
``fmi2DoStep`` then returns fmi2Discard with the reason logged again; a
non-finite input, a step size <= 0, a time that does not match the FMU's, or a
step the solver cannot finish (blow-up, lost particles, pressure solve not
converged) make that ``fmi2DoStep`` return fmi2Discard with the reason logged.
After a failed step the FMU refuses further steps until a state is restored
with ``fmi2SetFMUstate`` (or the instance is reset).
"""

from __future__ import annotations

import copy
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from warp_isph.errors import CaseError, SimulationError
from warp_isph.kinematics import set_named_inputs
from warp_isph.motion import DOFS, IN_PLANE, in_plane, pose_to_sname, to_sname

if TYPE_CHECKING:
    import warp as wp

    from warp_isph.case import Case
    from warp_isph.model import Model

    OspGroup = tuple[str, str, Sequence[str], str]     # (element, name, variables, unit)

log = logging.getLogger(__name__)

INPUT_NAMES: tuple[str, ...] = DOFS + tuple(f"{d}_vel" for d in DOFS) + tuple(f"{d}_acc" for d in DOFS)
LOAD_NAMES: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz")
COG_NAMES: tuple[str, ...] = ("cog_x", "cog_y", "cog_z")
AXES: tuple[str, ...] = ("z-up", "sname")
MODEL_NAME = "WarpIsphTank"
SLAVE_MODULE = "warp_isph_tank_fmu"
CONFIG_NAME = "warp_isph_fmu.json"

def output_names(wave_probes: Sequence[str], pressure_probes: Sequence[str]) -> tuple[str, ...]:
    """Output variable names for the given wave and pressure probe names."""
    return (LOAD_NAMES + COG_NAMES + tuple(f"eta_{n}" for n in wave_probes)
            + tuple(f"p_{n}" for n in pressure_probes))


def prepare_case(case: str | Path | Case, overrides: Sequence[str] = (), spacing: float = 0.0) -> Case:
    """A :class:`warp_isph.case.Case` with the spacing [m] override applied (0: none) and the case's own
    ``[motion]`` removed (the co-simulation streams the motion). CaseError for a bad case or
    override, overrides with a Case, or a spacing that is not a number >= 0."""
    from warp_isph.case import Case

    if isinstance(case, Case):
        if overrides:
            raise CaseError("overrides apply to a case name or file; pass them to Case.load instead")
        base = case
    else:
        base = Case.load(case, list(overrides))
    if not (isinstance(spacing, (int, float)) and not isinstance(spacing, bool) and math.isfinite(spacing)
            and spacing >= 0.0):
        raise CaseError(f"spacing = {spacing!r}: must be a number >= 0 m (0 = the case's spacing)")
    if (base.data.get("motion") or {}).get("kind", "none") != "none":
        log.info("%s: the case's [motion] is replaced by the co-simulation inputs", base.source)
    data = _plain_case_data(base.data)
    data["motion"] = {}
    if spacing > 0.0:
        data["numerics"]["spacing"] = float(spacing)
    return Case.from_dict(data, base.source, base.base_dir)


def _plain_case_data(data: dict) -> dict:
    """A deep copy of validated case data without the None defaults (TOML has no null)."""
    def strip(node):
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if v is not None}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node
    return strip(copy.deepcopy(data))


class TankCoSimulation:
    """An FMI-style co-simulation of a tank case, in Python.

    case: a built-in case name, a TOML path, a :class:`warp_isph.case.Case` or a
    :class:`warp_isph.Model` built in Python (no probes then); it is stepped by a
    :class:`warp_isph.coupling.CoupledTank` (``self.tank``) with the inputs held over
    each step; overrides: ``table.key=value`` strings (for a name or path);
    spacing: particle spacing [m] (0 = the case's); device: Warp device
    (None = Warp's default); axes: ``"z-up"`` (tank frame) or ``"sname"``
    (x forward, y starboard, z down) for inputs and outputs; include_static:
    True for total loads, False for loads minus those of the liquid at rest
    in the upright tank; pivot: centre of rotation [m] in the tank frame, z up
    like ``tank.reference_point`` of the case whatever ``axes`` (None = the
    case's reference point).

    Usage::

        cs = TankCoSimulation("cosine-sloshing", axes="sname")
        cs.setup(0.0)
        t, h = 0.0, 0.01
        for k in range(100):
            cs.set_inputs({"surge": a, "surge_vel": v, "surge_acc": acc})
            cs.do_step(t, h)               # advances exactly to t + h
            t += h
            out = cs.get_outputs()         # {"fx": ..., "eta_left": ..., ...}

    Errors: :class:`~warp_isph.errors.CaseError` (a ValueError) for bad
    parameters, ValueError for bad inputs or times, and
    :class:`~warp_isph.errors.SimulationError` for a step the solver cannot
    finish (after which ``do_step`` refuses until :meth:`set_state`).
    """

    def __init__(self, case: str | Path | Case | Model, *, overrides: Sequence[str] = (), spacing: float = 0.0,
                 device: wp.DeviceLike = None, axes: str = "z-up", include_static: bool = True,
                 pivot: Sequence[float] | None = None) -> None:
        import warp as wp

        from warp_isph.coupling import CoupledTank
        from warp_isph.model import Model

        if axes not in AXES:
            raise CaseError(f"axes = {axes!r} is not known; allowed: {', '.join(AXES)}")
        if not isinstance(include_static, (bool, np.bool_)):
            raise CaseError(f"include_static must be true or false (got {include_static!r})")
        self.axes = axes
        self.include_static = bool(include_static)
        if pivot is not None:
            p = np.asarray(pivot, dtype=np.float64).reshape(-1)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise CaseError(f"pivot must be [x, y, z] in metres (got {pivot!r})")
        if isinstance(case, Model):
            if overrides or spacing:
                raise CaseError("overrides and spacing apply to a case; a Model is built with its own spacing")
            self.case = None
            self.tank = CoupledTank(case, pivot=pivot)
        else:
            self.case = prepare_case(case, overrides, spacing)
            try:
                dev = wp.get_device(device)
            except (ValueError, RuntimeError) as exc:
                raise CaseError(f"device = {device!r}: {exc}; available: "
                                + ", ".join(str(d) for d in wp.get_devices())) from None
            self.tank = CoupledTank(self.case, pivot=pivot, device=dev)
        self.name = self.tank.name
        self.sim = self.tank.sim
        model = self.sim.model
        self.model = model
        ref = np.asarray(model.tank.reference_point, dtype=np.float64)
        self.pivot = self.tank.pivot
        probes = self.sim.probes
        self.wave_probes = tuple(p.name for p in probes.waves)
        self.pressure_probes = tuple(p.name for p in probes.pressures)
        self.output_names = output_names(self.wave_probes, self.pressure_probes)
        self.input_names = INPUT_NAMES
        self.dim = model.dim
        self.plane = model.tank.plane if model.dim == 2 else "xyz"
        self.liquid_mass = model.liquid_mass
        cog0 = model.initial_x[: model.n_fluid].mean(axis=0)
        self.cog0 = cog0
        weight = np.array([0.0, 0.0, -model.liquid_mass * model.gravity])
        self.static_force = weight
        self.static_moment = np.cross(cog0 - ref, weight)
        self._inputs = np.zeros(len(INPUT_NAMES))
        self._ignored_warned: set[str] = set()
        self.start_time: float | None = None
        self.time: float | None = None
        self.failed: str | None = None
        self._outputs: dict[str, float] = {}

    # -- FMI-style calls ------------------------------------------------------
    def setup(self, start_time: float = 0.0) -> None:
        """Start at ``start_time`` [s] from the case's initial state; computes the initial outputs."""
        t0 = float(start_time)
        if not math.isfinite(t0):
            raise ValueError(f"start_time must be finite (got {start_time!r})")
        if self.sim.steps:
            raise RuntimeError("setup() must come before the first step (build a new object to restart)")
        self.start_time = t0
        self.time = t0
        self._outputs = self._initial_outputs()

    def set_inputs(self, values: Mapping[str, float]) -> None:
        """Set inputs by name (:data:`INPUT_NAMES`; in the chosen axes, SI). Inputs not named keep
        their values; all are held over the following steps. ValueError for an unknown name or a
        non-finite value (nothing is changed then)."""
        self._inputs = set_named_inputs(self._inputs, values)

    def get_inputs(self) -> dict[str, float]:
        """The held inputs by name (:data:`INPUT_NAMES`; in the chosen axes, SI)."""
        return {n: float(v) for n, v in zip(INPUT_NAMES, self._inputs)}

    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance from ``current_time`` (must be this object's time) to ``current_time + step_size``
        [s], inputs held; outputs are then those at the end of the step."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) before do_step()")
        if self.failed is not None:
            raise SimulationError(f"a previous step failed ({self.failed}); restore a saved state first (fmi2SetFMUstate; in Python set_state())")
        t, h = float(current_time), float(step_size)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size must be > 0 s (got {step_size!r})")
        if not math.isfinite(t) or abs(t - self.time) > 1e-9 * max(1.0, abs(t)):
            raise ValueError(f"do_step at t = {t!r} s, but the tank is at t = {self.time!r} s "
                             "(restore a state to go back)")
        self.tank.set_motion(*self._tank_motion())      # held over the step
        try:
            self.tank.advance((t + h) - self.start_time - self.sim.time)
        except SimulationError as exc:
            self.failed = str(exc)
            raise
        self.time = t + h
        self._outputs = self._read_outputs()

    def get_outputs(self) -> dict[str, float]:
        """Outputs by name (:attr:`output_names`), at the current time."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) first")
        return dict(self._outputs)

    # -- state ----------------------------------------------------------------
    def get_state(self) -> TankState:
        """A copy of everything the next steps depend on (:meth:`Simulation.checkpoint_data`, the held
        inputs, the outputs, the clocks)."""
        if self.time is None:
            raise RuntimeError("call setup(start_time) first")
        arrays, meta = self.sim.checkpoint_data()
        arrays = {k: np.array(v, copy=True) for k, v in arrays.items()}
        return TankState(time=self.time, start_time=self.start_time, arrays=arrays, meta=copy.deepcopy(meta),
                         inputs=self._inputs.copy(), outputs=dict(self._outputs), case_name=self.name,
                         failed=self.failed)

    def set_state(self, state: TankState) -> None:
        """Go back (or forward) to a state from :meth:`get_state` of an object of the same case."""
        if state.n_particles != self.model.n or state.case_name != self.name:
            raise ValueError(f"state of case {state.case_name!r} with {state.n_particles} particles does not fit "
                             f"this tank ({self.name!r}, {self.model.n} particles)")
        self.sim.restore(state.arrays, copy.deepcopy(state.meta))
        self.time = state.time
        self.start_time = state.start_time
        self._inputs = np.asarray(state.inputs, dtype=np.float64).copy()
        self._outputs = dict(state.outputs)
        self.failed = state.failed
        self.tank.failed = state.failed
        self.tank.set_motion(*self._tank_motion(warn=False))

    def serialize_state(self) -> bytes:
        """:meth:`get_state` as bytes (:func:`pack_state`)."""
        return pack_state(self.get_state())

    def deserialize_state(self, data: bytes) -> None:
        """:meth:`set_state` from the bytes of :meth:`serialize_state`."""
        state, _ = unpack_state(data)
        if state is None:
            raise ValueError("the bytes hold no tank state")
        self.set_state(state)

    # -- helpers --------------------------------------------------------------
    def _tank_motion(self, warn: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Held inputs as (pose, vel, acc) in the tank's z-up convention, out-of-plane dof zeroed."""
        u = self._inputs.reshape(3, 6).copy()
        if self.axes == "sname":
            u = np.stack([pose_to_sname(row) for row in u])     # its own inverse
        if self.dim == 2:
            u, dropped = in_plane(u, self.plane)
            for d in dropped:
                if warn and d not in self._ignored_warned:
                    self._ignored_warned.add(d)
                    log.warning("a 2D %s tank cannot move in %s: that input is ignored (in-plane dof: %s)",
                                self.plane, d, ", ".join(IN_PLANE[self.plane]))
        return u[0], u[1], u[2]

    def _vec_out(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        return to_sname(v) if self.axes == "sname" else v

    def _pack_outputs(self, force, moment, cog, probes: Mapping[str, float]) -> dict[str, float]:
        f, m, c = self._vec_out(force), self._vec_out(moment), self._vec_out(cog)
        out = {n: float(v) for n, v in zip(LOAD_NAMES, [*f, *m])}
        out.update({n: float(v) for n, v in zip(COG_NAMES, c)})
        out.update({f"eta_{n}": float(probes[n]) for n in self.wave_probes})
        out.update({f"p_{n}": float(probes[n]) for n in self.pressure_probes})
        return out

    def _initial_outputs(self) -> dict[str, float]:
        return self._read_outputs()       # before the first step: a pressure solve of the initial state

    def _read_outputs(self) -> dict[str, float]:
        loads = self.sim.loads()
        force, moment = loads.force, loads.moment
        if not self.include_static:
            force, moment = force - self.static_force, moment - self.static_moment
        return self._pack_outputs(force, moment, loads.cog, self.sim.probes.evaluate(self.sim.state))


# the state's packing, the FMU's slave (fmu_slave) and its build (fmu_build), importable from here
from warp_isph.adapters.fmi_state import STATE_FORMAT, TankState, pack_state, unpack_state  # noqa: E402,F401
from warp_isph.adapters.fmu_build import (UNITS, _load_units, input_unit,  # noqa: E402,F401
                                          build_fmu, build_script_fmu, fix_model_description, osp_groups,  # noqa: E402,F401
                                          variable_unit, write_osp_model_description)
from warp_isph.adapters.fmu_slave import (_INPUT_DOC, _ForwardLogs, _output_doc, _quiet_warp, pin_globals,  # noqa: E402,F401
                                          slave_base)
