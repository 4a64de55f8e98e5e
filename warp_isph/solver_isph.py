"""``SolverISPH``: the projection ISPH step of Shao & Lo (2003) on Warp.

One step (all on the model's device, nothing allocated, no host copy):

1. neighbour list at r_t (hash grid, radius 2h + skin) — it also serves r*;
2. predictor (3)-(5): gravity, frame inertia and viscosity (24);
3. summation density rho* at r* and free-surface / dry-wall classification;
4. PPE (10) with the Laplacian (19), assembled on the neighbour list;
5. preconditioned CG (multigrid on the CPU, Jacobi on CUDA) warm-started from the last pressure;
6. correction (6)-(8) with the symmetric gradient (17), kernel-gradient corrected where the surface
   does not cut the support;
7. loads on the wall particles and the liquid centre of gravity.

The only host synchronisation is in :meth:`SolverISPH.stable_dt` (the
adaptive time step) and in the read-out methods (``loads``, ``stats``).
"""

from __future__ import annotations

import logging
import math
from typing import Callable
import numpy as np
import warp as wp

from .config import (NEIGHBOUR_SKIN, SolverConfig, density_term_step, density_weight, preconditioner_for,
                     relaxation_floor, relaxation_step, scheme)
from .errors import CaseError
from .free_surface import surface_thresholds
from .memory import check_fits
from .kernels import neighbours as KN
from .kernels import shifting as KSH
from .kernels import step as KS
from .kernels.loads import LOAD_ROW_WIDTH, wall_loads
from .loads import Loads
from .pressure_solve import JacobiPCG, Reducer
from .model import Control, Model, State
from .timestep import check_step, stable_dt, time_scale
from .smoothing import kernel_alpha, kernel_id, kernel_values, lattice_surface_ratios
from .threads import RowLauncher, resolve_threads
from .kernels.counters import FOLD_MAX
from .kernels.types import PPEMatrix, TankBox, fields, pairs, ppe_matrix, sph_constants, struct_of


log = logging.getLogger(__name__)


class SolverISPH:
    """Incompressible SPH solver of ``model`` (``config``: its options, None = defaults); owns its
    scratch buffers, not the states. The numerics are those of the scheme (:data:`warp_isph.config.SCHEMES`)
    the model was built for; the kernel and smoothing length are the model's. CaseError when
    ``config.scheme`` names another scheme than the model's.
    """

    def __init__(self, model: Model, config: SolverConfig | None = None) -> None:
        self.model = model
        self.config = config or SolverConfig()
        cfg = self.config
        if cfg.scheme is not None and cfg.scheme != model.scheme:
            raise CaseError(f"the model was built for scheme {model.scheme!r}, the solver is asked for "
                            f"{cfg.scheme!r}: build the model with ModelBuilder(..., scheme={cfg.scheme!r}) "
                            "or leave SolverConfig.scheme out")
        self.scheme = sch = scheme(model.scheme)
        dev = model.device
        self.device = dev
        n = model.n
        self.n = n
        dx, h = model.spacing, model.h
        self.inv_h = 1.0 / h
        self.kind = kernel_id(model.kernel)
        self.alpha = kernel_alpha(model.kernel, model.dim, h)
        self.eta2 = (0.1 * h) ** 2
        # the pair sums' constants, one kernel argument
        self.sph = sph_constants(model.particle_mass, model.rho_ref, self.inv_h, self.alpha, self.kind, self.eta2)
        self.radius = 2.0 * h + NEIGHBOUR_SKIN * dx
        if cfg.max_neighbours > 0:
            self.max_nbrs = cfg.max_neighbours
        else:
            ball = math.pi * (self.radius / dx) ** 2 if model.dim == 2 else 4.0 / 3.0 * math.pi * (self.radius / dx) ** 3
            self.max_nbrs = int(math.ceil(1.6 * ball)) + 8
        is_cpu = dev.is_cpu
        pre = preconditioner_for(cfg.ppe_preconditioner, is_cpu)
        check_fits(n, self.max_nbrs, dev, dx, multigrid=pre == "multigrid")
        nchunks = cfg.reductions or (1 if is_cpu else 1024)

        # neighbour grid: cells of the support radius 2h (measured on the seed case at 1 mm: cells
        # of the list's radius 2h + skin, or of half of it, build the list 10-20 % slower)
        self.cell_size = 2.0 * h
        lengths = model.tank.lengths3() + 2.0 * (model.wall_layers + 1) * dx
        dims = [max(1, min(256, int(math.ceil(L / self.cell_size)))) for L in lengths]
        if model.dim == 2:
            dims[1 if model.tank.plane == "xz" else 0] = 1
        self.grid_dims = dims
        self.grid = wp.HashGrid(*dims, device=dev)
        self.grid.reserve(n)

        z = lambda dtype, shape=n: wp.zeros(shape, dtype=dtype, device=dev)  # noqa: E731
        self.rows = RowLauncher(dev, resolve_threads(cfg.threads))
        self.nbr_count = z(wp.int32)
        self.nbr_index = z(wp.int32, (n, self.max_nbrs))
        # F = (dW/dr) / r of each listed pair at the step's predicted positions (the density pass)
        self.pair_f = z(float, (n, self.max_nbrs))
        # the pair passes' common argument: the neighbour lists, the fluid count and the constants
        self.pairs = pairs(self.nbr_count, self.nbr_index, model.n_fluid, self.sph)
        self.overflow = z(wp.int32, 1)
        self.x_star = z(wp.vec3)
        self.acc_visc = z(wp.vec3)
        self.rho_star = z(float)
        self.fluid_nbrs = z(wp.int32)
        self.surface_measure = z(float)
        self.ratio = z(float)
        self.volume = z(float)      # m / rho* (fluid), m / rho_ref (walls) [m^3]
        self.p_term = z(float)      # p / rho*^2 (walls: rho_ref) [m^5 / (kg s^2)]
        # the correction's kernel-gradient correction matrices (the identity where none applies)
        self.grad_corr = wp.full(n, wp.mat33(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), dtype=wp.mat33, device=dev)
        # their moment matrices, from the position-divergence pass (fluid rows) [-]
        self.moment = z(wp.mat33, n if sch.gradient_correction else 1)
        self.liquid = z(float)
        self.div_v = z(float)
        self.p_dir = z(float)
        self._r_top, self._r_second = lattice_surface_ratios(model.kernel, model.dim, h, dx)
        self._w_div = 0.0 if sch.ppe_source == "density" else 1.0
        self._rho_near = 0.0 if sch.one_sided_near_surface and sch.ppe_source != "density" else 1.0
        self._wall_neumann = int(sch.wall_rows == "neumann")
        # a wall particle's liquid contact: a fluid particle within this many h (Neumann rows couple a
        # wall particle to the liquid only, so any fluid particle in its support; the seed's rows
        # couple walls to walls too, and count contact within WALL_CONTACT_Q h)
        self._contact_q = 2.0 if self._wall_neumann else float(KS.WALL_CONTACT_Q)
        self.dirichlet = z(wp.int32)
        # the off-diagonal weights are float32 sums' terms (their exact values, stored in half the
        # bytes: the CG reads them once per iteration); the diagonal and the vectors are float64
        self.ppe = ppe_matrix(z(wp.float64), z(wp.float32, (n, self.max_nbrs)), z(wp.int32),
                              z(wp.int32, (n, self.max_nbrs)))
        self.dt = z(float, 1)
        # the time scale [s] of the density relaxation and of the CG's density tolerance (device copy)
        self.dt_scale = z(float, 1)
        self.speed_partial = z(float, nchunks)
        self.speed = z(float, 1)
        self.load_rows = z(wp.float64, (n, LOAD_ROW_WIDTH))
        self.load_reduce = Reducer(LOAD_ROW_WIDTH, nchunks, dev)
        self.nchunks = nchunks
        if cfg.side_wall_damping > 0.0 and model.dim == 3:
            raise CaseError("side_wall_damping models the front and back walls of a 2D section; a 3D tank "
                            "has its walls: allowed only in 2D (set it to 0)")
        if pre != "jacobi" and not is_cpu:
            raise CaseError(f"ppe_preconditioner = {cfg.ppe_preconditioner!r} is sequential and runs on the CPU "
                            "only; use 'jacobi' or 'auto' on CUDA")
        self.cg = JacobiPCG(n, nchunks, dev, cfg.ppe_tolerance, cfg.ppe_max_iterations,
                            density_tolerance=cfg.density_stop(pre), dt=self.dt_scale, capacity=self.ppe.offd.size,
                            preconditioner=pre)
        # the multigrid preconditioner groups the rows by their predicted positions, 2 l0 cells first
        self.cg.set_positions(self.x_star, 2.0 * dx)
        normal = np.zeros(3, dtype=np.float32)
        if model.dim == 2:
            normal[1 if model.tank.plane == "xz" else 0] = 1.0
        self.plane_normal = wp.vec3(*normal)
        self.full_tank = self._is_full_tank()
        # full tank: the lowest fluid pressure [Pa], the head of the roof's wall layers over
        # the top particle of the upright tank (its outermost roof layer then reads ~0)
        self.full_tank_pressure = model.rho_ref * model.gravity * (model.wall_layers + 0.5) * dx
        # a full tank's PPE has no Dirichlet row: singular (constant null space), made consistent
        # (zero-mean right-hand side) and its free constant fixed after the solve (_solve)
        self.surface = surface_thresholds(sch, model.dim, h, dx, self._r_top, self._r_second, self._contact_q,
                                          self.full_tank)
        self._rhs_rows = z(wp.float64, (n, 2))
        self._rhs_reduce = Reducer(2, nchunks, dev)
        self._shift = z(wp.float64, 1)
        self._min_partial = z(wp.float64, nchunks)
        if sch.shifting > 0.0:
            self.shift_dr = z(wp.vec3)
            self.shift_v = z(wp.vec3)
            self._w_dx = float(kernel_values(model.kernel, [dx], h, model.dim)[0])
        self.steps = 0              # steps this solver has taken (a statistic; the state counts its own)
        self._dt_rho = 0.0          # this step's density-term time scale (from the state, _neighbours)
        self._w_rho = 0.0           # and its weight (density_weight)
        self._rho_floor = relaxation_floor(sch, h, abs(model.gravity))     # the time scale's floor [s]
        self._dt = 0.0              # this step's dt
        # tank box for the wall-crossing safeguard: the wall surfaces, 0.1 spacing inside
        L3 = model.tank.lengths3()
        eps = 0.1 * dx
        lo = np.array([-0.5 * L3[0] + eps, -0.5 * L3[1] + eps, eps])
        hi = np.array([0.5 * L3[0] - eps, 0.5 * L3[1] - eps, L3[2] - eps if model.tank.closed else 1e30])
        axes = np.ones(3)
        if model.dim == 2:
            axes[1 if model.tank.plane == "xz" else 0] = 0.0
        self._box = struct_of(TankBox, lo=wp.vec3(*lo), hi=wp.vec3(*hi), axes=wp.vec3(*axes))
        self.wall_hits = z(wp.int32, 1)
        self.rho_rest = wp.array(model.rest_densities(), dtype=float, device=dev)
        self._layout = State(0, dev)
        self._layout.n, self._layout.n_fluid = model.n, model.n_fluid
        ref = np.asarray(model.tank.reference_point, dtype=np.float32)
        self.ref = wp.vec3(*ref)

    def _is_full_tank(self) -> bool:
        """True when the liquid fills a closed tank (no free surface)."""
        m = self.model
        return bool(m.tank.closed and m.still_water_level >= m.tank.height - 0.5 * m.spacing)

    # ------------------------------------------------------------------
    def build_neighbours(self, x: wp.array) -> None:
        """Rebuild the hash grid and neighbour list for positions ``x`` ((n,) vec3 [m], tank frame)."""
        self.grid.build(x, self.cell_size)
        self.rows.launch(KN.build_neighbour_list, self.n, [self.grid.id, x, self.radius, self.max_nbrs],
                         [self.nbr_count, self.nbr_index], counter=self.overflow, fold=FOLD_MAX)

    def check_step(self, state_in: State, state_out: State, control: Control, dt: float) -> None:
        """What :meth:`step` checks before it launches anything (:func:`warp_isph.timestep.check_step`)."""
        check_step(self, state_in, state_out, control, dt)

    def step(self, state_in: State, state_out: State, control: Control, dt: float) -> None:
        """Advance ``state_in`` by ``dt`` [s] into ``state_out`` under ``control``.

        Everything the step carries to the next is in ``state_out`` (:class:`State`): a
        snapshot assigned back steps again bit for bit. Checks its arguments first
        (:meth:`check_step`, ValueError); :meth:`health` says whether the result is sound."""
        self.check_step(state_in, state_out, control, dt)
        for _name, phase in self.phases(state_in, state_out, control, dt):
            phase()
        self.finish_step(state_in, state_out, dt)

    def finish_step(self, state_in: State, state_out: State, dt: float) -> None:
        """The step's scalars into ``state_out`` (after :meth:`phases` were run by hand)."""
        state_out.steps = state_in.steps + 1
        state_out.last_dt = float(dt)
        state_out.relaxation_dt = self._dt_rho
        state_out.stable_dt = state_in.stable_dt
        self.steps += 1

    def phases(self, state_in: State, state_out: State, control: Control, dt: float) -> list[tuple[str, Callable]]:
        """The step as (name, callable) pairs, in order (benchmarks time them one by one)."""
        return [
            ("neighbours", lambda: self._neighbours(state_in, dt)),
            ("predictor", lambda: self._predict(state_in, state_out, control)),
            ("density", lambda: self._density(state_out, control)),
            ("ppe_assembly", lambda: self._assemble(state_in, state_out, control)),
            ("cg", self._solve),
            ("correction", lambda: self._correct(state_in, state_out)),
            ("loads", lambda: self._loads(state_in, state_out)),
        ] + ([("shifting", lambda: self._shifting(state_out))] if self.scheme.shifting > 0.0 else [])

    def _shifting(self, state_out: State) -> None:
        """Particle shifting of the new positions (after the loads: they see the step's cloud)."""
        m = self.model
        coef = self.scheme.shifting * m.h * self._dt
        wp.launch(KS.particle_volume, dim=self.n, inputs=[state_out.particle_rho, m.n_fluid, m.particle_mass,
                                                          m.rho_ref], outputs=[self.volume], device=self.device)
        self.rows.launch(KSH.shift_compute, self.n, split=m.n_fluid,
                  inputs=[state_out.fields(), self.volume, self.pairs, self.dirichlet, self._w_dx, coef,
                          0.2 * m.spacing, self.plane_normal, self._box],
                  outputs=[self.shift_dr, self.shift_v])
        wp.launch(KSH.shift_apply, dim=self.n, inputs=[self.shift_dr, self.shift_v, m.n_fluid],
                  outputs=[state_out.particle_x, state_out.particle_v], device=self.device)

    def _neighbours(self, state_in: State, dt: float) -> None:
        self._dt = float(dt)
        scale = time_scale(dt, state_in.stable_dt)
        # the density term's step: a running mean of the time scale (docs/METHOD_NOTES.md)
        self._dt_rho = relaxation_step(state_in.relaxation_dt, scale)
        self._w_rho = density_weight(self.scheme, state_in.steps)
        wp.launch(KS.set_scalar, dim=1, inputs=[float(dt)], outputs=[self.dt], device=self.device)
        wp.launch(KS.set_scalar, dim=1, inputs=[scale], outputs=[self.dt_scale], device=self.device)
        self.build_neighbours(state_in.particle_x)

    def _predict(self, state_in: State, state_out: State, control: Control) -> None:
        m = self.model
        # the step's predicted fields x*, u*, rho* (u* is the output state's)
        self._star = fields(self.x_star, state_out.particle_v_star, self.rho_star)
        # without viscosity the predictor has no pair loop: too short to be worth a split
        self.rows.launch(KS.predict, self.n, split=m.n_fluid if m.viscosity > 0.0 else 0,
                  inputs=[state_in.fields(), self.pairs, m.viscosity, control.frame, self.dt,
                          self.plane_normal, self.scheme.predictor_theta, self.config.side_wall_damping,
                          float(self._wall_neumann)],
                  outputs=[self.x_star, state_out.particle_v_star, self.acc_visc])

    def _density(self, state_out: State, control: Control) -> None:
        """Density and velocity divergence at r*, then free-surface / dry-wall rows."""
        m, dev, n, nf, pr = self.model, self.device, self.n, self.model.n_fluid, self.pairs
        star = self._star
        self.rows.launch(KS.density, n, [star, pr, self._contact_q],
                         [self.rho_star, self.div_v, self.fluid_nbrs, self.liquid, self.pair_f])
        wp.launch(KS.density_ratio, dim=n, inputs=[self.rho_star, self.rho_rest], outputs=[self.ratio], device=dev)
        wp.launch(KS.particle_volume, dim=n, inputs=[self.rho_star, nf, m.particle_mass, m.rho_ref],
                  outputs=[self.volume], device=dev)
        sf = self.surface
        measure = self.ratio
        moments = int(self.scheme.gradient_correction)
        if self.scheme.free_surface == "divergence" or moments:
            # the fluid rows only: the wall rows' classification does not read it
            self.rows.launch(KS.div_position, nf, [star, self.volume, pr, self.pair_f, moments, self.plane_normal],
                             [self.surface_measure, self.moment])
        if self.scheme.free_surface == "divergence":
            measure = self.surface_measure
        wp.launch(KS.classify, dim=n,
                  inputs=[self.ratio, measure, self.fluid_nbrs, pr, sf.surface,
                          sf.wall, 1 - self._wall_neumann, self.liquid, sf.liquid, sf.min_fluid_neighbours],
                  outputs=[self.dirichlet], device=dev)
        if sf.second > 0.0:
            wp.launch(KS.classify_near_surface, dim=n,
                      inputs=[self.ratio, pr, sf.second],
                      outputs=[self.dirichlet], device=dev)
        wp.launch(KS.surface_pressure, dim=n,
                  inputs=[star, self.dirichlet, pr, self.pair_f, m.spacing,
                          self._r_top, self._r_second, control.frame, self.liquid],
                  outputs=[self.p_dir], device=dev)

    def _assemble(self, state_in: State, state_out: State, control: Control) -> None:
        self.rows.launch(KS.assemble_ppe, self.n,
                  inputs=[self._star, self.pairs, self.pair_f, self.dirichlet, self.p_dir, state_in.particle_p,
                          self.rho_rest, self.div_v, self._w_div, self._w_rho,
                          density_term_step(self._dt_rho, self._rho_floor), self._rho_near,
                          self.dt, self._wall_neumann, control.frame],
                  outputs=[self.ppe, self.cg.b, self.cg.x])

    def ppe_matrix(self) -> PPEMatrix:
        """The last step's PPE matrix (a :class:`~warp_isph.kernels.types.PPEMatrix`: row i is
        diag[i] on the diagonal and offd[i, k] at column col[i, k] for k < count[i]); its
        right-hand side is ``self.cg.b``."""
        return self.ppe

    def _solve(self) -> None:
        dev = self.device
        if self.full_tank:
            wp.launch(KS.rhs_rows, dim=self.n, inputs=[self.cg.b, self.dirichlet], outputs=[self._rhs_rows],
                      device=dev)
            total = self._rhs_reduce(self._rhs_rows, self.n)
            wp.launch(KS.rhs_remove_mean, dim=self.n, inputs=[self.cg.b, self.dirichlet, total], device=dev)
        self.cg.solve(self.ppe)
        if self.full_tank:
            # the free constant: the lowest fluid pressure is set to full_tank_pressure > 0 (a full tank's
            # liquid has no free surface to set its level; negative pressures would make the
            # particles clump -- tensile instability -- wherever the tank's motion puts the lowest
            # pressure, e.g. in the upper corner of a tilted tank)
            wp.launch(KS.min_pressure_partial, dim=self.nchunks,
                      inputs=[self.cg.x, self.dirichlet, self.model.n_fluid, self.nchunks],
                      outputs=[self._min_partial], device=dev)
            wp.launch(KS.pressure_reference, dim=1, inputs=[self._min_partial, self.nchunks, self.full_tank_pressure],
                      outputs=[self._shift], device=dev)
            wp.launch(KS.pressure_shift, dim=self.n, inputs=[self.cg.x, self.dirichlet, self._shift], device=dev)
        # walls push, never pull; the liquid keeps its suction only where the scheme says so
        first = self.model.n_fluid if (self.scheme.liquid_suction or self.full_tank) else 0
        wp.launch(KS.clamp_pressure, dim=self.n - first, inputs=[self.cg.x, first], device=dev)

    def _correct(self, state_in: State, state_out: State) -> None:
        m = self.model
        wp.launch(KS.pressure_term, dim=self.n, inputs=[self.cg.x, self.rho_star, m.n_fluid, m.rho_ref],
                  outputs=[self.p_term], device=self.device)
        if self.scheme.gradient_correction:
            self.rows.launch(KS.gradient_correction, self.n, split=m.n_fluid,
                             inputs=[self.moment, self.pairs, self.dirichlet], outputs=[self.grad_corr])
        self.rows.launch(KS.correct, self.n, split=m.n_fluid, counter=self.wall_hits,
                  inputs=[state_in.fields(), self._star, self.cg.x, self.p_term, self.pairs, self.pair_f, self.dt, self._box,
                          self.grad_corr],
                  outputs=[state_out.fields(), state_out.particle_p])

    def _loads(self, state_in: State, state_out: State) -> None:
        m = self.model
        # one launch: the pair loops are the wall rows', a small share of the particles
        wp.launch(wall_loads, dim=self.n, device=self.device,
                  inputs=[0, state_in.fields(), self._star, state_out.particle_p, state_out.particle_x, self.pairs,
                          self.pair_f, m.viscosity, self.ref, self.grad_corr],
                  outputs=[self.load_rows])
        self.load_reduce(self.load_rows, self.n)

    # -- host read-outs ---------------------------------------------------
    def stable_dt(self, state: State, control: Control) -> float:
        """Time step [s] from eqs. (25), (26) and a body-force limit (host sync); recorded in
        ``state.stable_dt`` (:func:`warp_isph.timestep.stable_dt`)."""
        return stable_dt(self, state, control)

    def loads(self) -> Loads:
        """The loads of the last step (host read, :class:`warp_isph.loads.Loads`)."""
        return Loads.from_totals(self.load_reduce.total.numpy())

    def readouts(self) -> dict[str, wp.array]:
        """The last step's read-out buffers (density ratio, free-surface rows, load totals, CG and
        safeguard counters): snapshots and checkpoints copy them, so read-outs after a restore match."""
        return {"ratio": self.ratio, "dirichlet": self.dirichlet, "load_total": self.load_reduce.total,
                "overflow": self.overflow, "cg_flags": self.cg.flags, "cg_sc": self.cg.sc,
                "wall_hits": self.wall_hits}

    def stats(self) -> dict:
        """Counters of the run so far: the CG's (:mod:`warp_isph.pressure_solve` stats), neighbour overflow,
        wall crossings the safeguard corrected, steps."""
        s = self.cg.stats()
        s["neighbour_overflow"] = int(self.overflow.numpy()[0])
        s["wall_crossings"] = int(self.wall_hits.numpy()[0])
        s["steps"] = self.steps
        return s

    def free_surface_flags(self) -> np.ndarray:
        """1 for the fluid particles treated as free surface in the last step."""
        return self.dirichlet.numpy()[: self.model.n_fluid].copy()
