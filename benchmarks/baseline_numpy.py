"""The baseline: the same projection-ISPH step in plain numpy / scipy.

This is what a user without warp_isph would write: vectorised numpy over a
pair list from ``scipy.spatial.cKDTree``, the PPE assembled as a scipy CSR
matrix and solved with ``scipy.sparse.linalg.cg`` and a Jacobi
preconditioner, all in float64. It reproduces, pass for pass, the algorithm
of :mod:`warp_isph.kernels.step` (read there for the equations):

* neighbours: every pair closer than ``2h + neighbour_skin * dx`` at the
  start-of-step positions (one list serves the predicted positions too);
* predictor (3)-(5) with the viscous term (24) and the frame's body force;
* summation density (13) at r*, velocity divergence in difference form
  (wall particles' predicted velocity f dt with Neumann wall rows);
* free surface: div r (or rho*/rho_rest) below the threshold, dry / inactive
  wall particles, the second-layer rule; Dirichlet values from the depth
  below the free surface (the liquid's colour within the part of the support
  the walls leave);
* PPE (10) with the Laplacian (19) and the mixed source, Neumann or seed wall
  rows; Dirichlet rows are identity rows, a Dirichlet neighbour's value moves
  to the right-hand side;
* Jacobi-PCG to the relative residual ``ppe_tolerance`` (||b - A p|| <=
  tol ||b|| over all rows), warm-started from the previous pressure;
* pressure clamps (walls never pull; the liquid too where the scheme says);
* correction (6)-(8) with the symmetric gradient (17), each pair kernel-gradient
  corrected by its two particles' mean correction
  where the scheme says (away from the free surface), the loads with the same pairs;
* loads on the wall particles (pressure and viscous, equal and opposite);
* particle shifting, where the scheme has it.

It takes the particles and constants from a :class:`warp_isph.Model`, the
numerics from the model's scheme (:data:`warp_isph.config.SCHEMES`), the
options from a :class:`warp_isph.SolverConfig`, the wall rest densities
from ``SolverISPH.rho_rest`` so both codes solve the same system, and the
adaptive step's rule from :func:`warp_isph.timestep.stable_step` (fed with the
speeds it computes itself).
Nothing of Warp runs here.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.baseline_operators import Frame, Kernel
from benchmarks.baseline_phases import BaselinePhases
from benchmarks.cases import PHASES
from warp_isph.config import (NEIGHBOUR_SKIN, density_term_step, density_weight, relaxation_floor, relaxation_step,
                              scheme)
from warp_isph.free_surface import DIVERGENCE_SURFACE_THRESHOLD
from warp_isph.timestep import stable_step


class BaselineISPH(BaselinePhases):
    """numpy/scipy twin of :class:`warp_isph.SolverISPH` (float64, host only).

    Dirichlet flags as in the solver: 0 = PPE row, 1 = free surface or dry
    wall, 2 = second free-surface layer, 4 = wall particle out of the problem
    (left out of every row).

    State is a dict of numpy arrays ``x, v, rho, p`` (shapes (n, 3), (n, 3),
    (n,), (n,)); :meth:`step` returns the new state. After a step,
    ``last`` holds the per-step diagnostics (CG iterations, Dirichlet flags,
    rho*, loads) and ``timings`` the seconds of each phase.
    """

    OUT_OF_PROBLEM = 4

    def __init__(self, model, rho_rest: np.ndarray, config=None):
        if config is None:
            from warp_isph import SolverConfig

            config = SolverConfig()
        cfg = config
        self.cfg = cfg
        self.model = model
        self.n = model.n
        self.nf = model.n_fluid
        self.dim = model.dim
        self.dx = model.spacing
        self.h = model.h
        self.mass = model.particle_mass
        self.rho_ref = model.rho_ref
        self.nu = model.viscosity
        self.sch = sch = scheme(model.scheme)
        self.k = Kernel(model.kernel, model.dim, model.h)
        self.eta2 = (0.1 * model.h) ** 2
        self.radius = 2.0 * model.h + NEIGHBOUR_SKIN * model.spacing
        self.rho_rest = np.asarray(rho_rest, dtype=np.float64).copy()
        self.r_top, self.r_second = self.k.surface_ratios(model.dim, model.spacing)
        self.surface_threshold = 0.5 * (self.r_top + self.r_second)
        self.divergence_threshold = DIVERGENCE_SURFACE_THRESHOLD * model.dim
        self.second_threshold = 0.5 * (self.r_second + 1.0)
        self.wall_threshold = sch.wall_threshold
        self.neumann = sch.wall_rows == "neumann"
        # a liquid filling a closed tank: no free surface, no Dirichlet row; the PPE is singular
        # (constant null space): zero-mean right-hand side, the constant fixed after the solve by
        # min over the fluid of p = full_tank_pressure (as the solver)
        self.full_tank = self._is_full_tank()
        self.full_tank_pressure = model.rho_ref * model.gravity * (model.wall_layers + 0.5) * model.spacing
        if self.full_tank:
            self.surface_threshold = self.divergence_threshold = self.wall_threshold = -1.0
            self.second_threshold = 0.0
        self.theta = sch.predictor_theta        # r* = r + theta u* dt
        self.side_damping = float(cfg.side_wall_damping)
        src = sch.ppe_source
        self.w_div = 0.0 if src == "density" else 1.0
        self.scheme = sch
        self.steps = 0          # steps taken (the density term's weight ramps in, as SolverISPH)
        self.dt_rho = 0.0       # the density term's step, a running mean (as SolverISPH)
        self.rho_floor = relaxation_floor(sch, model.h, abs(model.gravity))   # and its floor [s]
        self.rho_near = 0.0 if sch.one_sided_near_surface and src != "density" else 1.0
        self.tol = cfg.ppe_tolerance
        self.maxiter = cfg.ppe_max_iterations
        normal = np.zeros(3)
        if model.dim == 2:
            normal[1 if model.tank.plane == "xz" else 0] = 1.0
        self.plane_normal = normal
        # axes the particles spread along (the out-of-plane axis of a 2D tank is constant)
        self.axes = [0, 1, 2] if model.dim == 3 else [0 if model.tank.plane == "xz" else 1, 2]
        self.ref = np.asarray(model.tank.reference_point, dtype=np.float64)
        self.frame = Frame.upright(model.gravity)
        self.timings = {name: 0.0 for name in PHASES}
        self.last: dict = {}
        self.iterations: list[int] = []

    @property
    def box(self):
        m = self.model
        L3 = m.tank.lengths3()
        eps = 0.1 * m.spacing
        lo = np.array([-0.5 * L3[0] + eps, -0.5 * L3[1] + eps, eps])
        hi = np.array([0.5 * L3[0] - eps, 0.5 * L3[1] - eps, L3[2] - eps if m.tank.closed else 1e30])
        axes = [True, True, True]
        if m.dim == 2:
            axes[1 if m.tank.plane == "xz" else 0] = False
        return lo, hi, axes

    def _is_full_tank(self) -> bool:
        m = self.model
        return bool(m.tank.closed and m.still_water_level >= m.tank.height - 0.5 * m.spacing)

    # -- states -------------------------------------------------------------
    def initial_state(self) -> dict:
        """Same start as ``model.state()``: positions rounded to float32, at rest, rho = rho_ref, p = 0."""
        x = self.model.initial_x.astype(np.float32).astype(np.float64)
        return {"x": x, "v": np.zeros_like(x), "rho": np.full(self.n, self.rho_ref), "p": np.zeros(self.n)}

    @staticmethod
    def state_from_warp(state) -> dict:
        d = state.to_numpy()
        return {"x": d["particle_x"].astype(np.float64), "v": d["particle_v"].astype(np.float64),
                "rho": d["particle_rho"].astype(np.float64), "p": d["particle_p"].astype(np.float64)}

    def set_control(self, control) -> None:
        self.frame = Frame.from_control(control)

    # -- time step (host) ----------------------------------------------------
    def stable_dt(self, state: dict) -> float:
        cfg, fr = self.cfg, self.frame
        vmax = float(np.max(np.linalg.norm(state["v"][: self.nf], axis=1), initial=0.0))
        # the last step's pressure acceleration |u_n - u*| / dt, as the solver
        a_press = 0.0
        last = getattr(self, "_last_v_star", None)
        if last is not None and self._last_dt > 0.0:
            a_press = float(np.max(np.linalg.norm(state["v"][: self.nf] - last[: self.nf], axis=1),
                                   initial=0.0)) / self._last_dt
        return stable_step(vmax, a_press, fr.gravity, fr.accel, fr.omega, fr.omega_dot, spacing=self.dx, h=self.h,
                           viscosity=self.nu, length=float(np.max(self.model.tank.lengths3())), cfl=cfg.cfl,
                           dt_max=cfg.dt_max)

    # -- the step ------------------------------------------------------------
    def step(self, state: dict, dt: float) -> dict:
        out = {}
        self.dt_rho = relaxation_step(self.dt_rho, dt)
        self.w_rho = density_weight(self.scheme, self.steps)
        self.steps += 1
        ctx = {"state": state, "dt": float(dt), "dt_rho": density_term_step(self.dt_rho, self.rho_floor), "out": out}
        for name in PHASES:
            t0 = time.perf_counter()
            getattr(self, "_" + name)(ctx)
            self.timings[name] = time.perf_counter() - t0
        self._last_v_star = ctx["v_star"]
        self._last_dt = float(dt)
        return out

    # -- diagnostics ---------------------------------------------------------
    def nbytes(self, state: dict) -> int:
        """Bytes of the state arrays (the per-step temporaries are counted by the RSS peak)."""
        return int(sum(a.nbytes for a in state.values()))
