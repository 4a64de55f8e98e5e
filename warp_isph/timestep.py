"""The time step: its stable value, the time scale of a shorter one, and the checks of a step's
arguments (SI; used by :class:`warp_isph.SolverISPH`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .config import FORCE_DT_FACTOR, VISCOUS_DT_FACTOR
from .kernels.reduce import max_difference_partial, max_partials, max_speed_partial
from .model import Control, State

if TYPE_CHECKING:
    from .solver_isph import SolverISPH

# the largest dt a step takes, in units of the stable step last computed for its state
MAX_DT_OVER_STABLE = 4.0


def stable_dt(solver: SolverISPH, state: State, control: Control) -> float:
    """dt = min(cfl l0 / V_max (25), 0.1 l0^2 / nu (26), 0.1 sqrt(h / |f|_max), dt_max) [s],
    |f|_max the frame's body force plus the last step's pressure acceleration |u - u*| / dt
    (a dam break's toe is accelerated far beyond g in its first steps). One host sync;
    the result is recorded in ``state.stable_dt``. ValueError for a state of another model."""
    solver._layout.check_same_layout(state, "state")
    m, cfg, dev, nch = solver.model, solver.config, solver.device, solver.nchunks
    wp.launch(max_speed_partial, dim=nch, inputs=[state.particle_v, m.n_fluid, nch],
              outputs=[solver.speed_partial], device=dev)
    wp.launch(max_partials, dim=1, inputs=[solver.speed_partial, nch], outputs=[solver.speed], device=dev)
    vmax = float(solver.speed.numpy()[0])
    a_press = 0.0
    if state.steps > 0 and state.last_dt > 0.0:
        wp.launch(max_difference_partial, dim=nch, inputs=[state.particle_v, state.particle_v_star, m.n_fluid, nch],
                  outputs=[solver.speed_partial], device=dev)
        wp.launch(max_partials, dim=1, inputs=[solver.speed_partial, nch], outputs=[solver.speed], device=dev)
        a_press = float(solver.speed.numpy()[0]) / state.last_dt
    fm = control.motion
    dt = stable_step(vmax, a_press, *(np.array(v) for v in (fm.gravity, fm.accel, fm.omega, fm.omega_dot)),
                     spacing=m.spacing, h=m.h, viscosity=m.viscosity, length=float(np.max(m.tank.lengths3())),
                     cfl=cfg.cfl, dt_max=cfg.dt_max)
    state.stable_dt = dt
    return dt


def stable_step(v_max: float, a_press: float, gravity, accel, omega, omega_dot, *, spacing: float, h: float,
                viscosity: float, length: float, cfl: float, dt_max: float) -> float:
    """The stable time step [s] of :func:`stable_dt` from its host-side inputs: the largest fluid
    speed ``v_max`` [m/s], the last step's pressure acceleration ``a_press`` [m/s^2], the frame's
    gravity and origin acceleration [m/s^2], rate [rad/s] and angular acceleration [rad/s^2]
    (tank axes, 3-vectors), the particle spacing and smoothing length [m], the kinematic
    viscosity [m^2/s], the tank's largest side ``length`` [m] (the lever of the rotation terms),
    the CFL number and the largest step ``dt_max`` [s]."""
    dt = dt_max
    if v_max > 0.0:
        dt = min(dt, cfl * spacing / v_max)
    if viscosity > 0.0:
        dt = min(dt, VISCOUS_DT_FACTOR * spacing**2 / viscosity)
    amax = (np.linalg.norm(gravity) + np.linalg.norm(accel) + a_press
            + np.linalg.norm(omega_dot) * length + np.linalg.norm(omega) ** 2 * length)
    if amax > 0.0:
        dt = min(dt, FORCE_DT_FACTOR * math.sqrt(h / amax))
    return dt


def time_scale(dt: float, stable: float) -> float:
    """The time scale [s] of the PPE's density relaxation and of the CG's density tolerance for
    a step of ``dt``: dt itself, but no less than half the state's stable step ``stable``
    (what stable_dt() last returned for it; 0: dt alone). A step far shorter than the stable
    one (a co-simulation's first small communication step, a tiny output interval) would
    otherwise divide the density term by its tiny dt^2 (a pressure, and loads, growing like
    1/dt^2) and relax the CG's stop to nothing (its density error bound is eps / scale^2)."""
    return max(float(dt), 0.5 * float(stable))


def check_step(solver: SolverISPH, state_in: State, state_out: State, control: Control, dt: float) -> None:
    """ValueError with the reason unless both states belong to the solver's model, on its
    device, and are distinct, the control is a Control, and 0 < dt <= MAX_DT_OVER_STABLE x
    the stable step last computed for ``state_in``."""
    for what, st in (("state_in", state_in), ("state_out", state_out)):
        solver._layout.check_same_layout(st, what)
        if wp.get_device(st.device) != wp.get_device(solver.device):
            raise ValueError(f"{what} is on {st.device}, the model on {solver.device}")
    if state_in is state_out:
        raise ValueError("state_in and state_out are the same State: step into another one")
    if not isinstance(control, Control):
        raise ValueError(f"control: expected a warp_isph Control, got {type(control).__name__}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r}: the time step must be a finite number > 0 [s]")
    if state_in.stable_dt > 0.0 and dt > MAX_DT_OVER_STABLE * state_in.stable_dt:
        raise ValueError(f"dt = {dt:.4g} s is more than {MAX_DT_OVER_STABLE:g} x the stable step "
                         f"{state_in.stable_dt:.4g} s (stable_dt): take shorter steps")
