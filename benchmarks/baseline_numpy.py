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
* correction (6)-(8) with the symmetric gradient (17);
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

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from warp_isph.config import NEIGHBOUR_SKIN, density_weight, relaxation_step, scheme
from warp_isph.kernels.step import WALL_CONTACT_Q
from warp_isph.free_surface import DIVERGENCE_SURFACE_THRESHOLD
from warp_isph.smoothing import lattice_neighbours
from warp_isph.timestep import stable_step

PHASES = ("neighbours", "predictor", "density", "ppe_assembly", "cg", "correction", "loads", "shifting")


# -- kernel (support 2h), float64 -------------------------------------------
def kernel_alpha(name: str, dim: int, h: float) -> float:
    if name == "cubic":
        sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]
    else:
        sigma = {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]
    return sigma / h**dim


class Kernel:
    def __init__(self, name: str, dim: int, h: float):
        self.name = name
        self.h = h
        self.inv_h = 1.0 / h
        self.alpha = kernel_alpha(name, dim, h)

    def w(self, r: np.ndarray) -> np.ndarray:
        q = r * self.inv_h
        a = self.alpha
        if self.name == "wendland":
            t = np.clip(1.0 - 0.5 * q, 0.0, None)
            return np.where(q < 2.0, a * t**4 * (2.0 * q + 1.0), 0.0)
        t = np.clip(2.0 - q, 0.0, None)
        return np.where(q < 1.0, a * (1.0 - 1.5 * q * q + 0.75 * q**3), np.where(q < 2.0, a * 0.25 * t**3, 0.0))

    def dwdr(self, r: np.ndarray) -> np.ndarray:
        q = r * self.inv_h
        c = self.alpha * self.inv_h
        if self.name == "wendland":
            t = np.clip(1.0 - 0.5 * q, 0.0, None)
            return np.where(q < 2.0, c * (-5.0 * q * t**3), 0.0)
        t = np.clip(2.0 - q, 0.0, None)
        return np.where(q < 1.0, c * (-3.0 * q + 2.25 * q * q), np.where(q < 2.0, c * (-0.75 * t * t), 0.0))

    def grad(self, rij: np.ndarray, r: np.ndarray) -> np.ndarray:
        """grad_i W(r_i - r_j) for pair vectors rij (m, 3) and their lengths r."""
        safe = np.where(r < 1.0e-12, 1.0, r)
        f = np.where(r < 1.0e-12, 0.0, self.dwdr(r) / safe)
        return rij * f[:, None]

    def surface_ratios(self, dim: int, dx: float) -> tuple[float, float]:
        """rho/rho_full of the top and second layer of a lattice under a flat surface."""
        n = int(math.ceil(2.0 * self.h / dx)) + 1
        axis = np.arange(-n, n + 1) * dx
        grids = np.meshgrid(*([axis] * dim), indexing="ij")
        w = self.w(np.sqrt(sum(g**2 for g in grids)))
        up = grids[-1]
        full = w.sum()
        return float(w[up <= 0.0].sum() / full), float(w[up <= dx + 1e-12 * dx].sum() / full)


@dataclass
class Frame:
    """Tank-frame motion (tank axes, SI): gravity, origin acceleration, omega, omega_dot."""

    gravity: np.ndarray
    accel: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray

    @classmethod
    def from_control(cls, control) -> "Frame":
        fm = control.motion
        return cls(*(np.array(getattr(fm, k), dtype=np.float64) for k in ("gravity", "accel", "omega", "omega_dot")))

    @classmethod
    def upright(cls, g: float) -> "Frame":
        z = np.zeros(3)
        return cls(np.array([0.0, 0.0, -g]), z, z, z)

    def body_force(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        w = self.omega
        return (self.gravity - self.accel - np.cross(self.omega_dot, x)
                - np.cross(w, np.cross(w, x)) - 2.0 * np.cross(w, v))


def _sum(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Per-particle sums of pair values (scalar or (m, 3))."""
    if values.ndim == 1:
        return np.bincount(index, weights=values, minlength=n)
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(values.shape[1])], axis=1)


class BaselineISPH:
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
        ctx = {"state": state, "dt": float(dt), "dt_rho": self.dt_rho, "out": out}
        for name in PHASES:
            t0 = time.perf_counter()
            getattr(self, "_" + name)(ctx)
            self.timings[name] = time.perf_counter() - t0
        self._last_v_star = ctx["v_star"]
        self._last_dt = float(dt)
        return out

    def _neighbours(self, c: dict) -> None:
        x = c["state"]["x"]
        tree = cKDTree(x[:, self.axes])
        pairs = tree.query_pairs(self.radius, output_type="ndarray")
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
        order = np.argsort(i, kind="stable")
        c["I"] = i[order].astype(np.int64)
        c["J"] = j[order].astype(np.int64)

    def _predictor(self, c: dict) -> None:
        s = c["state"]
        x, v, rho = s["x"], s["v"], s["rho"]
        nf, dt = self.nf, c["dt"]
        a = np.zeros((self.n, 3))
        if self.nu > 0.0:
            I, J = c["I"], c["J"]
            keep = I < nf
            I, J = I[keep], J[keep]
            rij = x[I] - x[J]
            r2 = np.einsum("ij,ij->i", rij, rij)
            r = np.sqrt(r2)
            rho_j = np.where(J < nf, rho[J], self.rho_ref)
            ss = rho[I] + rho_j
            vj = np.where((J < nf)[:, None], v[J], 0.0)
            coef = 4.0 * self.mass * self.nu * ss * r * self.k.dwdr(r) / (ss * ss * (r2 + self.eta2))
            a = _sum(I, coef[:, None] * (v[I] - vj), self.n)
        xs = x.copy()
        vs = np.zeros_like(v)
        f = self.frame.body_force(x[:nf], v[:nf]) + a[:nf] - self.side_damping * v[:nf]
        f -= np.outer(f @ self.plane_normal, self.plane_normal)   # 2D: no out-of-plane force
        us = v[:nf] + f * dt
        vs[:nf] = us
        if self.neumann:        # walls: u* = f dt, the part their Neumann pressure takes out again
            fw = self.frame.body_force(x[nf:], np.zeros_like(x[nf:]))
            fw -= np.outer(fw @ self.plane_normal, self.plane_normal)
            vs[nf:] = fw * dt
        xs[:nf] = x[:nf] + self.theta * us * dt
        c["x_star"], c["v_star"], c["acc_visc"] = xs, vs, a

    def _density(self, c: dict) -> None:
        I, J = c["I"], c["J"]
        xs, vs = c["x_star"], c["v_star"]
        n, nf, m = self.n, self.nf, self.mass
        rij = xs[I] - xs[J]
        r = np.sqrt(np.einsum("ij,ij->i", rij, rij))
        w = self.k.w(r)
        gw = self.k.grad(rij, r)
        c["rij"], c["r"], c["gw"] = rij, r, gw
        rho = m * self.k.w(np.zeros(1))[0] + m * _sum(I, w, n)
        div = _sum(I, np.einsum("ij,ij->i", vs[J] - vs[I], gw), n) * m / self.rho_ref
        # liquid contact: a fluid particle within WALL_CONTACT_Q h (seed wall rows) or the support (Neumann)
        q = 2.0 if self.neumann else WALL_CONTACT_Q
        n_contact = np.bincount(I, weights=((J < nf) & (r < q * self.h)).astype(np.float64), minlength=n)
        nfl = n_contact > 0
        ratio = rho / self.rho_rest
        # the liquid fraction of the support the walls leave, c_f / (1 - c_w)
        c_wall = m * _sum(I, np.where(J >= nf, w, 0.0), n) / self.rho_ref
        liquid = (rho / self.rho_ref - c_wall) / np.maximum(1.0 - c_wall, 0.05)
        # free-surface measure
        if self.sch.free_surface == "divergence":
            rho_pair = np.where(np.arange(n) < nf, rho, self.rho_ref)
            measure = -_sum(I, m / rho_pair[J] * np.einsum("ij,ij->i", rij, gw), n)
            threshold = self.divergence_threshold
        else:
            measure, threshold = ratio, self.surface_threshold
        # classify: fluid by the measure (1 = free surface); walls: dry (ratio, 1), or out of the
        # problem (4) with no fluid in their support and no such wall neighbour
        dirichlet = np.zeros(n, dtype=np.int32)
        dirichlet[:nf] = measure[:nf] < threshold
        if self.sch.free_surface == "divergence" and not self.full_tank:
            # also a low liquid fraction beside the walls, or a splash (fewer fluid neighbours than
            # 1/16 of a full lattice's), as the solver
            splash = lattice_neighbours(self.dim, q * self.h, self.dx) // 16
            dirichlet[:nf] |= (liquid[:nf] < self.surface_threshold) | (n_contact[:nf] < splash)
        wall_nbr_active = np.bincount(I, weights=((J >= nf) & nfl[J]).astype(np.float64), minlength=n) > 0
        active = nfl if self.neumann else nfl | wall_nbr_active
        walls = slice(nf, n)
        dirichlet[walls] = np.where(ratio[walls] < self.wall_threshold, 1,
                                    np.where(active[walls], 0, self.OUT_OF_PROBLEM))
        # second free-surface layer
        if self.second_threshold > 0.0:
            cand = (I < nf) & (J < nf) & (dirichlet[J] == 1)
            touch = np.bincount(I, weights=cand.astype(np.float64), minlength=n) > 0
            second = touch & (dirichlet == 0) & (ratio < self.second_threshold)
            second[nf:] = False
            dirichlet[second] = 2
        # Dirichlet values: depth below the free surface times the normal body force
        p_dir = np.zeros(n)
        sel = np.nonzero((dirichlet != 0) & (np.arange(n) < nf))[0]
        if len(sel):
            depth = self.dx * np.clip(0.5 + (liquid[sel] - self.r_top) / (self.r_second - self.r_top), 0.0, 2.0)
            cvec = _sum(I, gw, n)[sel] * (m / self.rho_ref)
            lc = np.linalg.norm(cvec, axis=1)
            ok = lc > 1.0e-6 * self.k.inv_h
            nrm = -cvec / np.where(ok, lc, 1.0)[:, None]
            f = self.frame.body_force(xs[sel], vs[sel])
            val = self.rho_ref * depth * np.maximum(0.0, -np.einsum("ij,ij->i", f, nrm))
            p_dir[sel] = np.where(ok, val, 0.0)
        c.update(rho_star=rho, div_v=div, ratio=ratio, dirichlet=dirichlet, p_dir=p_dir, fluid_active=nfl)

    def _ppe_assembly(self, c: dict) -> None:
        I, J, r = c["I"], c["J"], c["r"]
        n, nf = self.n, self.nf
        rho, dirichlet, p_dir = c["rho_star"], c["dirichlet"], c["p_dir"]
        rho_pair = np.where(np.arange(n) < nf, rho, self.rho_ref)
        ss = rho_pair[I] + rho_pair[J]
        wl = -8.0 * self.mass * r * self.k.dwdr(r) / (ss * ss * (r * r + self.eta2))
        wl = np.where(dirichlet[J] == self.OUT_OF_PROBLEM, 0.0, wl)
        if self.neumann:        # Neumann wall rows couple a wall particle to the liquid alone
            wl = np.where((I >= nf) & (J >= nf), 0.0, wl)
        diag = _sum(I, wl, n)
        dj = dirichlet[J] != 0
        bd = _sum(I, np.where(dj, wl * p_dir[J], 0.0), n)
        near = np.bincount(I, weights=(dj & (J < nf) & (wl > 0.0)).astype(np.float64), minlength=n) > 0
        dt = c["dt"]
        drho = rho - self.rho_rest
        if self.rho_near < 1.0:
            drho = np.where(near, np.maximum(drho, 0.0), drho)
        dr = c["dt_rho"]
        b = -self.w_div * c["div_v"] / dt + self.w_rho * drho / (self.rho_ref * dr * dr)
        if self.neumann:
            # wall rows: the operator applied to the body-force pressure field (dp/dn = rho f.n)
            xs = c["x_star"]
            wall = I >= nf
            fm = self.frame.body_force(0.5 * (xs[I] + xs[J]), np.zeros((len(I), 3)))
            bn = _sum(I, np.where(wall, wl * np.einsum("ij,ij->i", fm, xs[I] - xs[J]), 0.0), n)
            b[nf:] = self.rho_ref * bn[nf:]
        b += bd
        dirr = dirichlet != 0
        b[dirr] = p_dir[dirr]
        diag[dirr] = 1.0
        keep = (~dirr[I]) & (~dj) & (wl != 0.0)
        off = sp.csr_matrix((-wl[keep], (I[keep], J[keep])), shape=(n, n))
        A = (off + sp.diags(diag)).tocsr()
        if self.full_tank:
            act = ~dirr
            if act.any():
                b[act] -= b[act].mean()
        x0 = c["state"]["p"].astype(np.float64).copy()
        x0[dirr] = p_dir[dirr]
        c.update(A=A, b=b, diag=diag, x0=x0)

    def _cg(self, c: dict) -> None:
        it = [0]

        def count(_xk):
            it[0] += 1

        M = sp.diags(1.0 / c["diag"])
        # the solver's density stop, dt^2 ||r||_rms < eps over all n rows: ||r|| < sqrt(n) eps / dt^2
        atol = math.sqrt(self.n) * self.cfg.density_stop("jacobi") / c["dt"] ** 2
        p, info = spla.cg(c["A"], c["b"], x0=c["x0"], rtol=self.tol, atol=atol, maxiter=self.maxiter, M=M,
                          callback=count)
        if self.full_tank:
            act = c["dirichlet"] == 0
            fluid = act.copy()
            fluid[self.nf:] = False
            if fluid.any():
                p[act] += self.full_tank_pressure - p[fluid].min()
        first = self.nf if (self.sch.liquid_suction or self.full_tank) else 0
        p[first:] = np.maximum(p[first:], 0.0)     # walls push, never pull; the liquid where the scheme says
        c["p"] = p
        c["cg_iterations"] = it[0]
        c["cg_info"] = info
        self.iterations.append(it[0])

    def _correction(self, c: dict) -> None:
        I, J, gw = c["I"], c["J"], c["gw"]
        s = c["state"]
        n, nf, m, dt = self.n, self.nf, self.mass, c["dt"]
        rho, p = c["rho_star"], c["p"]
        rho_pair = np.where(np.arange(n) < nf, rho, self.rho_ref)
        coef = p[I] / rho[I] ** 2 + p[J] / rho_pair[J] ** 2
        a = -m * _sum(I, coef[:, None] * gw, n)
        x_new = s["x"].copy()
        v_new = np.zeros_like(s["v"])
        vn = c["v_star"][:nf] + a[:nf] * dt
        v_new[:nf] = vn
        x_new[:nf] = s["x"][:nf] + 0.5 * (s["v"][:nf] + vn) * dt
        # the solver's wall-crossing safeguard: back onto the liquid side, no velocity into the wall
        lo, hi, axes = self.box
        for ax in range(3):
            if axes[ax]:
                below, above = x_new[:nf, ax] < lo[ax], x_new[:nf, ax] > hi[ax]
                x_new[:nf, ax] = np.clip(x_new[:nf, ax], lo[ax], hi[ax])
                vn[below, ax] = np.maximum(vn[below, ax], 0.0)
                vn[above, ax] = np.minimum(vn[above, ax], 0.0)
        v_new[:nf] = vn
        out = c["out"]
        out.update(x=x_new, v=v_new, rho=rho.copy(), p=p.copy())

    def _loads(self, c: dict) -> None:
        I, J = c["I"], c["J"]
        s, out = c["state"], c["out"]
        n, nf, m = self.n, self.nf, self.mass
        sel = (I >= nf) & (J < nf)
        Iw, Jf = I[sel], J[sel]
        p, rho = out["p"], c["rho_star"]
        rij = s["x"][Iw] - c["x_star"][Jf]
        r = np.sqrt(np.einsum("ij,ij->i", rij, rij))
        coef = m * m * (p[Iw] / self.rho_ref**2 + p[Jf] / rho[Jf] ** 2)
        fp = -_sum(Iw, coef[:, None] * self.k.grad(rij, r), n)
        fv = np.zeros((n, 3))
        if self.nu > 0.0:
            r0 = s["x"][Iw] - s["x"][Jf]
            r2 = np.einsum("ij,ij->i", r0, r0)
            rr = np.sqrt(r2)
            ss = s["rho"][Jf] + self.rho_ref
            cv = 4.0 * m * self.nu * ss * rr * self.k.dwdr(rr) / (ss * ss * (r2 + self.eta2))
            fv = -_sum(Iw, (m * cv)[:, None] * s["v"][Jf], n)
        arm = s["x"] - self.ref
        xf = out["x"][:nf]
        self.last_loads = {
            "force_pressure": fp.sum(axis=0), "force_viscous": fv.sum(axis=0),
            "moment_pressure": np.cross(arm, fp).sum(axis=0), "moment_viscous": np.cross(arm, fv).sum(axis=0),
            "cog": xf.mean(axis=0),
        }
        self.last = {k: c[k] for k in ("rho_star", "ratio", "dirichlet", "p_dir", "cg_iterations", "cg_info")}
        self.last["n_pairs"] = len(I)

    def _shifting(self, c: dict) -> None:
        """The solver's particle shifting of the new positions (warp_isph.kernels.shifting)."""
        A = self.sch.shifting
        if A <= 0.0:
            return
        out = c["out"]
        x, v, rho = out["x"], out["v"], out["rho"]
        I, J = c["I"], c["J"]
        n, nf, m = self.n, self.nf, self.mass
        dirichlet = c["dirichlet"]
        rij = x[I] - x[J]
        r = np.sqrt(np.einsum("ij,ij->i", rij, rij))
        gw = self.k.grad(rij, r)
        rho_pair = np.where(np.arange(n) < nf, rho, self.rho_ref)
        vol = m / rho_pair[J]
        wr = self.k.w(r) / float(self.k.w(np.array([self.dx]))[0])
        gc = _sum(I, (vol * (1.0 + 0.2 * wr**4))[:, None] * gw, n)[:nf]
        gn = _sum(I, vol[:, None] * gw, n)[:nf]
        fl = J < nf
        du = np.where(fl[:, None], v[J] - v[I], 0.0)
        gu = _sum(I, (vol[:, None, None] * du[:, :, None] * gw[:, None, :]).reshape(-1, 9), n)[:nf].reshape(nf, 3, 3)
        near = (dirichlet[:nf] != 0) | (np.bincount(I, weights=(fl & (dirichlet[J] != 0)).astype(np.float64),
                                                    minlength=n)[:nf] > 0)
        pn = self.plane_normal
        gc -= np.outer(gc @ pn, pn)
        dr = -(A * self.h * c["dt"]) * np.linalg.norm(v[:nf], axis=1)[:, None] * gc
        gn -= np.outer(gn @ pn, pn)
        ln = np.linalg.norm(gn, axis=1)
        tang = near & (ln > 0.0)
        nrm = gn / np.where(ln > 0.0, ln, 1.0)[:, None]
        dr[tang] -= np.einsum("ij,ij->i", dr[tang], nrm[tang])[:, None] * nrm[tang]
        ld = np.linalg.norm(dr, axis=1)
        cap = 0.2 * self.dx
        dr *= np.where(ld > cap, cap / np.where(ld > 0.0, ld, 1.0), 1.0)[:, None]
        lo, hi, axes = self.box
        xn = x[:nf] + dr
        for ax in range(3):
            if axes[ax]:
                dr[(xn[:, ax] < lo[ax]) | (xn[:, ax] > hi[ax]), ax] = 0.0
        v_new = v[:nf] + np.einsum("nij,nj->ni", gu, dr)
        out["x"] = x.copy()
        out["v"] = v.copy()
        out["x"][:nf] += dr
        out["v"][:nf] = v_new

    # -- diagnostics ---------------------------------------------------------
    def nbytes(self, state: dict) -> int:
        """Bytes of the state arrays (the per-step temporaries are counted by the RSS peak)."""
        return int(sum(a.nbytes for a in state.values()))
