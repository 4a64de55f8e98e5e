"""The phases of the numpy baseline's step, one method each, in the order of ``PHASES``.

Each phase reads and extends the step's context dict ``c`` (the state, dt,
the pair list, the predicted fields, the PPE, the new state in ``c["out"]``);
the constants they use are those :class:`benchmarks.baseline_numpy.BaselineISPH`
sets up.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from benchmarks.baseline_operators import pair_sum
from warp_isph.kernels.step import WALL_CONTACT_Q
from warp_isph.smoothing import lattice_neighbours


class BaselinePhases:
    """The phases of :class:`BaselineISPH`: neighbours, predictor, density, PPE assembly, CG, correction, loads,
    shifting."""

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
            a = pair_sum(I, coef[:, None] * (v[I] - vj), self.n)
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
        rho = m * self.k.w(np.zeros(1))[0] + m * pair_sum(I, w, n)
        div = pair_sum(I, np.einsum("ij,ij->i", vs[J] - vs[I], gw), n) * m / self.rho_ref
        # liquid contact: a fluid particle within WALL_CONTACT_Q h (seed wall rows) or the support (Neumann)
        q = 2.0 if self.neumann else WALL_CONTACT_Q
        n_contact = np.bincount(I, weights=((J < nf) & (r < q * self.h)).astype(np.float64), minlength=n)
        nfl = n_contact > 0
        ratio = rho / self.rho_rest
        # the liquid fraction of the support the walls leave, c_f / (1 - c_w)
        c_wall = m * pair_sum(I, np.where(J >= nf, w, 0.0), n) / self.rho_ref
        liquid = (rho / self.rho_ref - c_wall) / np.maximum(1.0 - c_wall, 0.05)
        # free-surface measure
        if self.sch.free_surface == "divergence":
            rho_pair = np.where(np.arange(n) < nf, rho, self.rho_ref)
            measure = -pair_sum(I, m / rho_pair[J] * np.einsum("ij,ij->i", rij, gw), n)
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
            cvec = pair_sum(I, gw, n)[sel] * (m / self.rho_ref)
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
        diag = pair_sum(I, wl, n)
        dj = dirichlet[J] != 0
        bd = pair_sum(I, np.where(dj, wl * p_dir[J], 0.0), n)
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
            bn = pair_sum(I, np.where(wall, wl * np.einsum("ij,ij->i", fm, xs[I] - xs[J]), 0.0), n)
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
        if self.scheme.gradient_correction:
            corr = self._gradient_correction(c)
            gw = 0.5 * (np.einsum("pab,pb->pa", corr[I], gw) + np.einsum("pab,pb->pa", corr[J], gw))
            c["gw_corrected"] = gw
        a = -m * pair_sum(I, coef[:, None] * gw, n)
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

    def _gradient_correction(self, c: dict) -> np.ndarray:
        """The solver's kernel-gradient correction matrices, (n, 3, 3): (sum_j V_j grad W_ij (x)
        (r_j - r_i) + the section's normal's outer product)^-1 for fluid particles that are no
        Dirichlet row and have no fluid neighbour that is one, where its determinant exceeds 0.1;
        the identity elsewhere."""
        I, J, gw, rij = c["I"], c["J"], c["gw"], c["rij"]
        n, nf, m = self.n, self.nf, self.mass
        vol = np.where(np.arange(n) < nf, m / c["rho_star"], m / self.rho_ref)
        pn = self.plane_normal
        outer = (vol[J][:, None, None] * gw[:, :, None] * rij[:, None, :]).reshape(-1, 9)
        mom = np.outer(pn, pn)[None] - pair_sum(I, outer, n).reshape(n, 3, 3)
        dirichlet = c["dirichlet"]
        cut = np.bincount(I, weights=((J < nf) & (dirichlet[J] != 0)).astype(np.float64), minlength=n) > 0
        ok = (np.arange(n) < nf) & (dirichlet == 0) & ~cut
        ok[ok] = np.linalg.det(mom[ok]) > 0.1
        out = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        out[ok] = np.linalg.inv(mom[ok])
        return out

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
        # the pressure pair as the correction applied it (its gradient corrected where the scheme says)
        gw = c["gw_corrected"][sel] if "gw_corrected" in c else self.k.grad(rij, r)
        fp = -pair_sum(Iw, coef[:, None] * gw, n)
        fv = np.zeros((n, 3))
        if self.nu > 0.0:
            r0 = s["x"][Iw] - s["x"][Jf]
            r2 = np.einsum("ij,ij->i", r0, r0)
            rr = np.sqrt(r2)
            ss = s["rho"][Jf] + self.rho_ref
            cv = 4.0 * m * self.nu * ss * rr * self.k.dwdr(rr) / (ss * ss * (r2 + self.eta2))
            fv = -pair_sum(Iw, (m * cv)[:, None] * s["v"][Jf], n)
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
        gc = pair_sum(I, (vol * (1.0 + 0.2 * wr**4))[:, None] * gw, n)[:nf]
        gn = pair_sum(I, vol[:, None] * gw, n)[:nf]
        fl = J < nf
        du = np.where(fl[:, None], v[J] - v[I], 0.0)
        gu = pair_sum(I, (vol[:, None, None] * du[:, :, None] * gw[:, None, :]).reshape(-1, 9), n)
        gu = gu[:nf].reshape(nf, 3, 3)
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
